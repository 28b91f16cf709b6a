"""Node-group builders: the reusable groups, the scene light group and the
per-material generator."""
