"""Screenshot of exported keys in Blender's graph editor (a real Blender window under Xvfb).

Blender as a module (``bpy``) has no window; a Blender program has. On Debian::

    apt-get install blender xvfb python3-numpy      # Blender 3.4.1; its glTF importer needs numpy
    blender -b --factory-startup --python-expr \
        "import bpy; bpy.ops.wm.save_as_mainfile(filepath='/tmp/empty.blend')"   # opening a file skips the splash
    PYTHONPATH=src .venv/bin/python -c "import keyposes, numpy as np; from keyposes.exporters import export; \
        m = keyposes.read('src/keyposes/data/02_01_walk.bvh'); \
        export(m, [1, 22, 41, 73, 101, 136, 155, 175, 205, 237, 271, 297, 326, 343], '/tmp/keys.glb')"
    xvfb-run -a -s "-screen 0 1500x850x24" blender /tmp/empty.blend \
        --python tools/blender_graph_screenshot.py -- /tmp/keys.glb docs/img/blender_graph_editor.png

The keys above are the ``optimal`` keys at 4 % of CMU 02_01 (file frames). The script runs
inside Blender: it sets the scene to the file's rate (``extras.keyposes.fps``) before importing,
as the glTF importer needs, shows the two hip joints' quaternion curves in a graph editor over
the main area, and saves a screenshot of the window.
"""

import json
import struct
import sys

import bpy


def _fps(path):
    with open(path, "rb") as fh:
        data = fh.read()
    if data[:4] == b"glTF":  # GLB: 12-byte header, then the JSON chunk
        length = struct.unpack("<I", data[12:16])[0]
        doc = json.loads(data[20 : 20 + length])
    else:
        doc = json.loads(data)
    return doc["scenes"][0]["extras"]["keyposes"]["fps"]


argv = sys.argv[sys.argv.index("--") + 1 :]
glb, out = argv[0], argv[1]
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
sc = bpy.context.scene
sc.render.fps = int(round(_fps(glb)))
bpy.ops.import_scene.gltf(filepath=glb)
arm = [o for o in sc.objects if o.type == "ARMATURE"][0]
for o in sc.objects:
    o.select_set(False)
arm.select_set(True)
bpy.context.view_layer.objects.active = arm
act = arm.animation_data.action
sc.frame_start, sc.frame_end = 0, int(act.frame_range[1])
keep = ('pose.bones["LeftUpLeg"].rotation_quaternion', 'pose.bones["RightUpLeg"].rotation_quaternion')
for fc in act.fcurves:
    fc.hide = fc.data_path not in keep
    fc.select = fc.data_path in keep
win = bpy.context.window_manager.windows[0]
screen = win.screen
areas = sorted(screen.areas, key=lambda a: -a.width * a.height)
big = areas[0]
big.type = "GRAPH_EDITOR"
for a in screen.areas:
    for sp in a.spaces:
        ds = getattr(sp, "dopesheet", None)
        if ds is not None:
            ds.show_only_selected = False
    if a.type == "DOPESHEET_EDITOR" or a.type == "TIMELINE":
        a.ui_type = "DOPESHEET"
sc.frame_current = 150


def later():
    with bpy.context.temp_override(window=win, area=big, region=[r for r in big.regions if r.type == "WINDOW"][0]):
        bpy.ops.graph.view_all()
    return None


def shoot():
    with bpy.context.temp_override(window=win):
        bpy.ops.screen.screenshot(filepath=out)
    bpy.ops.wm.quit_blender()


bpy.app.timers.register(later, first_interval=1.0)
bpy.app.timers.register(shoot, first_interval=3.0)
