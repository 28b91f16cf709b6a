// SPDX-License-Identifier: GPL-3.0-or-later

/* Fixed Function: a Flamenco job type rendering with the extension's batch
 * command, `blender -q -c fixed_function FILE --frames CHUNK ...`, one task
 * per chunk of frames, each chunk's JSON summary beside its frames.
 *
 * Install: copy this file into the `scripts/` folder beside the
 * flamenco-manager executable and restart the Manager. Every Worker needs
 * Blender with the extension installed (see docs/manual/farm.md).
 *
 * Example job (POST /api/v3/jobs):
 *
 * {
 *   "type": "fixed-function", "name": "shot 10", "priority": 50, "submitter_platform": "linux",
 *   "settings": {
 *     "blendfile": "/render/shot10.blend", "frames": "1-24", "chunk_size": 4,
 *     "render_output_path": "/render/frames/shot10/######",
 *     "engine": "FIXED_FUNCTION", "resolution": "1920x1080", "samples": 0,
 *     "render_settings": "fixed-function", "format": "png", "check": false
 *   }
 * }
 */

const JOB_TYPE = {
    label: "Fixed Function",
    description: "Render frames with fixed-function lighting (blender -c fixed_function), one task per chunk",
    settings: [
        // Settings for artists to determine (as Flamenco's own Blender job types name them):
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: {
            showLinkButton: true,
            description: "Scene frame range",
          },
          description: "Frames to render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 4, propargs: {min: 1}, visible: "submission",
          description: "Number of frames to render in one task (one Blender start each)" },

        // render_output_root + add_path_components determine the value of render_output_path.
        { key: "render_output_root", type: "string", subtype: "dir_path", visible: "submission",
          description: "Base directory of where render output is stored. Will have some job-specific parts appended to it" },
        { key: "add_path_components", type: "int32", default: 0, propargs: {min: 0, max: 32}, visible: "submission",
          description: "Number of path components of the current blend file to use in the render output path" },
        { key: "render_output_path", type: "string", subtype: "file_path", editable: false,
          eval: "str(Path(abspath(settings.render_output_root), last_n_dir_parts(settings.add_path_components), jobname, '{timestamp}', '######'))",
          description: "Final file path of where render output will be saved: the last run of '#' is the frame number" },

        // What the batch command adds:
        { key: "engine", type: "string", default: "FILE", visible: "submission",
          choices: ["FILE", "FIXED_FUNCTION", "CYCLES", "EEVEE"],
          description: "Render engine: the file's own (FILE), the Fixed Function engine, Cycles or EEVEE" },
        { key: "resolution", type: "string", default: "", visible: "submission",
          description: "Image size as WIDTHxHEIGHT, such as 1920x1080; empty for the file's own" },
        { key: "samples", type: "int32", default: 0, propargs: {min: 0, max: 65536}, visible: "submission",
          description: "Samples per pixel; 0 for the default (1 with the fixed-function render settings, else the file's)" },
        { key: "render_settings", type: "string", default: "fixed-function", visible: "submission",
          choices: ["fixed-function", "file"],
          description: "The fixed-function render settings (one sample at pixel centres, Standard view), or the file's own" },
        { key: "format", type: "string", default: "png", visible: "submission", choices: ["png", "exr"],
          description: "PNG (8-bit) or EXR (float, linear)" },
        { key: "check", type: "bool", default: false, visible: "submission",
          description: "Compare each frame with the float64 oracle (--check: the checkout's render.py as {blender} only)" },

        // Automatically evaluated settings:
        { key: "blendfile", type: "string", required: true, description: "Path of the Blend file to render", visible: "web" },
    ]
};

function compileJob(job) {
    print("Fixed Function job submitted");
    print("job: ", job);

    const settings = job.settings;
    // Settings a submission left out (through the API) take their defaults.
    for (const setting of JOB_TYPE.settings) {
        if (settings[setting.key] === undefined && setting.default !== undefined) {
            settings[setting.key] = setting.default;
        }
    }
    if (settings.resolution && !/^\d+[xX]\d+$/.test(settings.resolution)) {
        throw `resolution must be WIDTHxHEIGHT (such as 1920x1080) or empty, not "${settings.resolution}"`;
    }
    const renderOutput = renderOutputPath(job);
    // When the job is investigated later, it shows the render output actually used:
    settings.render_output_path = renderOutput;

    const renderDir = path.dirname(renderOutput);
    for (const task of authorRenderTasks(settings, renderDir, renderOutput)) {
        job.addTask(task);
    }
}

// Field replacement on the render output path, as Flamenco's own job types do it.
function renderOutputPath(job) {
    const template = job.settings.render_output_path;
    if (!template) {
        throw "no render_output_path setting!";
    }
    return template.replace(/{([^}]+)}/g, (match, group0) => {
        switch (group0) {
        case "timestamp":
            return formatTimestampLocal(job.created);
        default:
            return match;
        }
    });
}

// The batch command's options shared by every task of the job.
function batchArgs(settings) {
    const args = ["--format", settings.format || "png"];
    if (settings.engine && settings.engine != "FILE") {
        args.push("--engine", settings.engine);
    }
    if (settings.resolution) {
        args.push("--resolution", settings.resolution);
    }
    if (settings.samples > 0) {
        args.push("--samples", `${settings.samples}`);
    }
    if (settings.render_settings == "file") {
        args.push("--keep-render-settings");
    }
    if (settings.check) {
        args.push("--check");
    }
    // A requeued task keeps the frames a killed one finished (each is
    // written whole, then moved into place), as Flamenco's Blender job
    // types do with use_overwrite = False.
    args.push("--skip-existing");
    return args;
}

function authorRenderTasks(settings, renderDir, renderOutput) {
    const tasks = [];
    const shared = batchArgs(settings);
    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const task = author.Task(`render-${chunk}`, "blender");
        const command = author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "",  // not Flamenco's default "-b -y": -c must come first (it implies -b)
            argsBefore: ["-q", "-c", "fixed_function"],
            blendfile: settings.blendfile,
            args: ["--frames", chunk, "-o", renderOutput,
                   "--json", path.join(renderDir, `fixed_function-${chunk}.json`)].concat(shared),
        }, frameCount(chunk));
        task.addCommand(command);
        tasks.push(task);
    }
    return tasks;
}
