# The manual (docs/manual/*.md) as HTML, for the extension to open from where
# it is installed: `make manual` builds it into manual/ (committed, shipped
# in the zip). No site yet, so plain relative files that open as file://.
site_name: Fixed Function manual
docs_dir: manual
site_dir: ../manual
use_directory_urls: false
strict: true
theme:
  name: readthedocs
  highlightjs: false
  navigation_depth: 2
# Search needs a web server: opened as files, it would find nothing.
plugins: []
hooks:
  - manual_html.py
markdown_extensions:
  - toc
  - tables
  - fenced_code
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - index.md
  - For artists:
      - settings.md
      - per-vertex.md
      - color-texture.md
      - presets.md
      - navigation.md
      - render-engine.md
      - troubleshooting.md
  - For pipelines:
      - batch.md
      - farm.md
      - backends.md
      - real-scenes.md
