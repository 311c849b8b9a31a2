"""Headless tests of the NFDT Blender add-on, run inside Blender:

  blender -b --factory-startup --python-exit-code 1 --python test_addon.py \
      -- --zip nfdt_blender.zip [--draco-decode TOOL]
         [--server nfdt-server --client nfdt-client --model MODEL]

Always: installs and enables the add-on from the zip the build made, checks
its UI registers, that its Draco buffers decode in libdraco (TOOL) to the
same vertices in the same order, and that a server that is down gives an
error report with the transport's message. With --server: starts a real
nfdt-server on a free loopback port, transfers shape keys onto a synthetic
target and compares them with nfdt-client transfer-rig, retargets 30 frames
(shape keys and PC2 cache) and compares with nfdt-client retarget, checks the
re-run replaces only the add-on's keys, cancellation writes nothing, and a
stopped server gives an error report.
"""

import argparse
from array import array
import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import traceback

import addon_utils
import bpy

ADDON = "nfdt_blender"


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser()
    p.add_argument("--zip", required=True)
    p.add_argument("--draco-decode", default="")
    p.add_argument("--server", default="")
    p.add_argument("--client", default="")
    p.add_argument("--model", default="")
    p.add_argument("--default-model", default="")
    p.add_argument("--body", default="")
    return p.parse_args(argv)


def check(condition, message):
    if not condition:
        raise AssertionError(message)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def install_addon(zip_path):
    scripts = bpy.utils.user_resource("SCRIPTS", path="addons")
    shutil.rmtree(os.path.join(scripts, ADDON), ignore_errors=True)
    bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
    addon_utils.enable(ADDON, default_set=True, handle_error=None)
    check(ADDON in bpy.context.preferences.addons, "add-on not enabled")
    check(hasattr(bpy.types, "NFDT_PT_panel"), "panel not registered")
    check(hasattr(bpy.ops.nfdt, "transfer_shape_keys") and
          hasattr(bpy.ops.nfdt, "retarget"), "operators not registered")
    check(hasattr(bpy.context.scene, "nfdt"), "scene settings missing")
    import nfdt_blender
    check(os.path.dirname(nfdt_blender.__file__).startswith(scripts),
          "add-on imported from %s, not the installed zip" %
          nfdt_blender.__file__)


def set_server(address, token=""):
    prefs = bpy.context.preferences.addons[ADDON].preferences
    prefs.server_address = address
    prefs.token = token


def expect_report(op, needle, **kwargs):
    """Runs an operator that must fail; returns its report text."""
    try:
        op(**kwargs)
    except RuntimeError as e:
        text = str(e)
        check(needle in text, "report %r lacks %r" % (text, needle))
        return text
    raise AssertionError("operator succeeded, expected a %s report" % needle)


def make_object(name, positions, faces):
    mesh = bpy.data.meshes.new(name)
    verts = [tuple(positions[3 * i:3 * i + 3])
             for i in range(len(positions) // 3)]
    mesh.from_pydata(verts, [], [tuple(f) for f in faces])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def select_only(obj):
    for o in bpy.context.scene.objects:
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def grid(n, size):
    """A wavy n x n quad grid, `size` millimetres wide."""
    positions, faces = [], []
    for j in range(n):
        for i in range(n):
            x, y = size * i / (n - 1), size * j / (n - 1)
            positions += [x, y, 0.1 * size * math.sin(x / size * 3.0)]
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            faces.append((a, a + 1, a + n + 1, a + n))
    return positions, faces


# ------------------------------------------------------------- offline part

def test_draco_against_libdraco(tool):
    from nfdt_blender import draco
    positions, faces = grid(20, 100.0)
    tris = [v for f in faces for v in (f[0], f[1], f[2], f[0], f[2], f[3])]
    with tempfile.TemporaryDirectory() as tmp:
        for name, data, want_faces in (
                ("frame.drc", draco.encode_point_cloud(positions), None),
                ("mesh.drc", draco.encode_mesh(positions, array("i", tris)),
                 tris)):
            path = os.path.join(tmp, name)
            with open(path, "wb") as f:
                f.write(data)
            out = subprocess.run([tool, path], capture_output=True,
                                 text=True, check=True).stdout.split("\n")
            got_v = [float(t) for line in out if line.startswith("V ")
                     for t in line.split()[1:]]
            got_f = [int(t) for line in out if line.startswith("F ")
                     for t in line.split()[1:]]
            check(len(got_v) == len(positions), "%s: %d values decoded" %
                  (name, len(got_v)))
            err = max(abs(a - b) for a, b in zip(got_v, positions))
            check(err < 1e-5, "%s: libdraco decodes off by %g" % (name, err))
            if want_faces is not None:
                check(got_f == want_faces, "mesh: triangles changed")
    print("draco: point cloud and mesh decode in libdraco, order kept")


def test_server_down_report():
    port = free_port()  # nothing listens there
    set_server("127.0.0.1:%d" % port)
    positions, faces = grid(4, 10.0)
    target = make_object("down_target", positions, faces)
    select_only(target)
    text = expect_report(bpy.ops.nfdt.transfer_shape_keys, "UNAVAILABLE")
    check("127.0.0.1:%d" % port in text, "report names no server: " + text)
    check(target.data.shape_keys is None, "keys written despite the error")
    expect_report(bpy.ops.nfdt.connect, "UNAVAILABLE")
    bpy.data.objects.remove(target)
    print("server down: reported as", text.strip().splitlines()[-1])


# ------------------------------------------------------------- service part

class Server:

    def __init__(self, binary, model):
        self.port = free_port()
        self.proc = subprocess.Popen(
            [binary, "--model", model, "--listen", "127.0.0.1:%d" % self.port,
             "--threads", "2"], stdout=subprocess.PIPE, stderr=sys.stderr,
            text=True)
        line = self.proc.stdout.readline()
        check("listening on" in line, "nfdt-server did not start: %r" % line)
        self.address = "127.0.0.1:%d" % self.port
        from nfdt_blender import client
        deadline = time.time() + 120
        with client.Client(self.address) as c:
            while c.health() != "SERVING":
                check(time.time() < deadline, "server never SERVING")
                time.sleep(0.2)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(60)


def write_obj(path, positions, faces):
    with open(path, "w") as f:
        for i in range(len(positions) // 3):
            f.write("v %.9g %.9g %.9g\n" % tuple(positions[3 * i:3 * i + 3]))
        for face in faces:
            f.write("f %s\n" % " ".join(str(v + 1) for v in face))


def read_obj_positions(path):
    values = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                values += [float(t) for t in line.split()[1:4]]
    return values


def key_positions(obj, name):
    block = obj.data.shape_keys.key_blocks[name]
    return [c for p in block.data for c in p.co]


def evaluated(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    values = [c for v in mesh.vertices for c in v.co]
    ev.to_mesh_clear()
    return values


def max_diff(a, b):
    check(len(a) == len(b), "%d vs %d values" % (len(a), len(b)))
    return max(abs(x - y) for x, y in zip(a, b))


def extent(values):
    return max(max(values[a::3]) - min(values[a::3]) for a in range(3))


def test_service(args):
    from nfdt_blender import client, draco
    server = Server(args.server, args.model)
    tmp = tempfile.mkdtemp(prefix="nfdt_blender_")
    try:
        set_server(server.address)
        bpy.ops.nfdt.connect()
        with client.Client(server.address) as c:
            info = c.info(include_template_neutral=True)
        check(info.shape_names, "server has no template shapes")
        t_pos, t_tris = info.template_neutral
        t_faces = [t_tris[i:i + 3] for i in range(0, len(t_tris), 3)]
        size = extent(t_pos)
        # A synthetic target: the template stretched and bulged.
        cx = sum(t_pos[0::3]) / (len(t_pos) // 3)
        s_pos = []
        for i in range(0, len(t_pos), 3):
            x, y, z = t_pos[i:i + 3]
            s_pos += [cx + 1.08 * (x - cx), 0.95 * y,
                      z + 0.03 * size * math.cos((x - cx) / size * 3.0)]
        target = make_object("target", s_pos, t_faces)
        select_only(target)
        # The artist's own key must survive re-runs.
        target.shape_key_add(name="Basis", from_mix=False)
        artist = target.shape_key_add(name="artist_key", from_mix=False)
        bpy.ops.nfdt.transfer_shape_keys()
        names = list(target["nfdt_shape_keys"])
        check(names == info.shape_names, "keys %s != template %s" %
              (names, info.shape_names))
        tol = 1e-3 * size + 1e-4
        target_obj = os.path.join(tmp, "target.obj")
        write_obj(target_obj, s_pos, t_faces)
        rig_dir = os.path.join(tmp, "rig")
        subprocess.run([args.client, "transfer-rig", "--server",
                        server.address, "--target", target_obj, "--out",
                        rig_dir], check=True)
        worst = 0.0
        for name in names:
            ref = read_obj_positions(os.path.join(rig_dir, name + ".obj"))
            worst = max(worst, max_diff(key_positions(target, name), ref))
        check(worst < tol, "shape keys differ from nfdt-client by %g mm "
              "(tolerance %g)" % (worst, tol))
        print("transfer: %d keys, max |add-on - nfdt-client| = %.3g mm" %
              (len(names), worst))
        # Re-run: same keys, replaced not duplicated, artist key kept.
        count = len(target.data.shape_keys.key_blocks)
        bpy.ops.nfdt.transfer_shape_keys()
        check(len(target.data.shape_keys.key_blocks) == count,
              "re-run changed the key count")
        check("artist_key" in target.data.shape_keys.key_blocks,
              "artist key removed")
        del artist

        # The same target in Blender's axes (+Z up, the face along -Y): with
        # the axis settings its keys are nfdt-client's for the same axes, and
        # turned back they move as the +Y-up keys do (a target of the
        # template's topology given other axes is registered as any other
        # mesh, so not to the last bit).
        z_pos = []
        for i in range(0, len(s_pos), 3):
            x, y, z = s_pos[i:i + 3]
            z_pos += [x, -z, y]
        z_target = make_object("target_z_up", z_pos, t_faces)
        select_only(z_target)
        settings = bpy.context.scene.nfdt
        settings.target_up, settings.target_front = "POSITIVE_Z", "NEGATIVE_Y"
        bpy.ops.nfdt.transfer_shape_keys()
        settings.target_up = settings.target_front = "AUTO"
        z_obj = os.path.join(tmp, "target_z_up.obj")
        write_obj(z_obj, z_pos, t_faces)
        z_rig = os.path.join(tmp, "rig_z_up")
        subprocess.run([args.client, "transfer-rig", "--server",
                        server.address, "--target", z_obj, "--target-up", "+z",
                        "--target-front", "-y", "--out", z_rig], check=True)
        worst = moved = off = 0.0
        count = 0
        for name in names:
            k = key_positions(z_target, name)
            ref = read_obj_positions(os.path.join(z_rig, name + ".obj"))
            worst = max(worst, max_diff(k, ref))
            y_keys = key_positions(target, name)
            for i in range(0, len(k), 3):
                x, y, z = k[i:i + 3]
                back = (x, z, -y)
                moved += math.dist(y_keys[i:i + 3], s_pos[i:i + 3])
                off += math.dist(back, y_keys[i:i + 3])
                count += 1
        check(worst < tol, "+Z-up keys differ from nfdt-client's by %g mm "
              "(tolerance %g)" % (worst, tol))
        check(off < 0.1 * moved, "+Z-up keys turned back differ from the "
              "+Y-up keys by %g mm a vertex, which move %g" %
              (off / count, moved / count))
        print("axes: max |+Z-up keys - nfdt-client| = %.3g mm; turned back, "
              "%.3g mm a vertex from the +Y-up keys, which move %.3g" %
              (worst, off / count, moved / count))
        select_only(target)

        # Template animated by a shape key over 30 frames.
        template = make_object("template", t_pos, t_faces)
        template.shape_key_add(name="Basis", from_mix=False)
        smile = template.shape_key_add(name="wave", from_mix=False)
        wave = []
        for i in range(0, len(t_pos), 3):
            x, y, z = t_pos[i:i + 3]
            wave += [x, y + 0.05 * size * math.sin((x - cx) / size * 6.0), z]
        smile.data.foreach_set("co", wave)
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, 30
        for f in (1, 30):
            smile.value = (f - 1) / 29.0
            smile.keyframe_insert("value", frame=f)
        scene.nfdt.target = target
        scene.nfdt.use_scene_range = True
        select_only(template)

        frames_dir = os.path.join(tmp, "frames")
        os.makedirs(frames_dir)
        for f in range(1, 31):
            scene.frame_set(f)
            write_obj(os.path.join(frames_dir, "f%03d.obj" % f),
                      evaluated(template), t_faces)
        out_dir = os.path.join(tmp, "retarget")
        subprocess.run([args.client, "retarget", "--server", server.address,
                        "--target", target_obj, "--frames", frames_dir,
                        "--out", out_dir, "--position-bits", "0", "--quiet"],
                       check=True)
        scene.frame_set(1)

        # Cancelling mid-stream writes nothing.
        from nfdt_blender import ui
        keys_before = len(target.data.shape_keys.key_blocks)
        job = ui.RetargetJob(bpy.context, template, target)
        job.step(bpy.context, budget=3)
        job.cancel()
        check(len(target.data.shape_keys.key_blocks) == keys_before,
              "cancel left keys behind")
        check("nfdt_retarget_keys" not in target, "cancel tagged keys")
        check(scene.frame_current == 1, "cancel did not restore the frame")

        scene.nfdt.output = "SHAPE_KEYS"
        bpy.ops.nfdt.retarget()
        made = list(target["nfdt_retarget_keys"])
        check(len(made) == 30, "%d retarget keys" % len(made))
        worst = 0.0
        for f in range(1, 31):
            scene.frame_set(f)
            ref = read_obj_positions(os.path.join(out_dir,
                                                  "frame_%06d.obj" % (f - 1)))
            worst = max(worst, max_diff(_keyed_shape(target, f), ref))
        check(worst < tol, "retargeted keys differ from nfdt-client by %g" %
              worst)
        print("retarget (shape keys): 30 frames, max diff %.3g mm" % worst)
        bpy.ops.nfdt.retarget()
        check(len(target["nfdt_retarget_keys"]) == 30 and
              len(target.data.shape_keys.key_blocks) == keys_before + 30,
              "retarget re-run duplicated keys")

        # Baked PC2 cache played by a Mesh Cache modifier.
        scene.nfdt.output = "CACHE"
        scene.nfdt.cache_path = os.path.join(tmp, "cache.pc2")
        bpy.ops.nfdt.retarget()
        for o_key in target.data.shape_keys.key_blocks:
            o_key.mute = True
        worst = 0.0
        for f in (1, 15, 30):
            scene.frame_set(f)
            ref = read_obj_positions(os.path.join(out_dir,
                                                  "frame_%06d.obj" % (f - 1)))
            worst = max(worst, max_diff(evaluated(target), ref))
        check(worst < tol, "PC2 playback differs from nfdt-client by %g" %
              worst)
        print("retarget (PC2 cache): playback max diff %.3g mm" % worst)

        # Bad mesh: a template with the wrong vertex count.
        other_pos, other_faces = grid(5, size)
        wrong = make_object("wrong_template", other_pos, other_faces)
        select_only(wrong)
        expect_report(bpy.ops.nfdt.retarget, "INVALID_ARGUMENT")

        # Server stopped: an error report, nothing written.
        server.stop()
        select_only(target)
        count = len(target.data.shape_keys.key_blocks)
        text = expect_report(bpy.ops.nfdt.transfer_shape_keys, "UNAVAILABLE")
        check(len(target.data.shape_keys.key_blocks) == count,
              "keys changed after a failed call")
        print("stopped server: reported as", text.strip().splitlines()[-1])
    finally:
        server.stop()
        shutil.rmtree(tmp, ignore_errors=True)


def read_obj(path):
    """Positions (flat) and polygons (0-based vertex lists) of an OBJ."""
    positions, faces = [], []
    with open(path) as f:
        for line in f:
            words = line.split()
            if not words:
                continue
            if words[0] == "v":
                positions += [float(t) for t in words[1:4]]
            elif words[0] == "f":
                faces.append([int(w.split("/")[0]) - 1 for w in words[1:]])
    return positions, faces


def test_whole_body(args):
    """A whole character as a rigger has it in Blender (issue 28): the
    MakeHuman body of ../shared (decimetres, quads, +Y up as its OBJ holds
    it), "mm per unit" 100, through the default model. Its shape keys are
    nfdt-client's for the same file (`--target-units dm`: the server sees
    the same polygons), and every vertex the service leaves still (the body
    below the neck) keeps its basis coordinates to the bit in every key."""
    if not args.body or not os.path.exists(args.body):
        print("whole body: skipped, no %s (set NFDT_SHARED_DATA_DIR)" %
              args.body)
        return
    server = Server(args.server, args.default_model)
    tmp = tempfile.mkdtemp(prefix="nfdt_blender_body_")
    try:
        set_server(server.address)
        positions, faces = read_obj(args.body)
        body = make_object("makehuman", positions, faces)
        check(len(body.data.polygons) == len(faces), "polygons lost")
        select_only(body)
        settings = bpy.context.scene.nfdt
        settings.mm_per_unit = 100.0
        started = time.time()
        bpy.ops.nfdt.transfer_shape_keys()
        seconds = time.time() - started
        settings.mm_per_unit = 1.0
        names = list(body["nfdt_shape_keys"])
        check("jawOpen" in names, "no jawOpen key: %s" % names)
        # nfdt-client on the millimetres the add-on sent (its float32
        # basis times 100, rounded to float32, written exactly): the same
        # registration. (The file's own decimetres, read in double, register
        # a few hundredths to 0.3 mm differently: the registration is that
        # sensitive to float32 rounding of its input.)
        basis = key_positions(body, "Basis")
        sent = array("f", (v * 100.0 for v in basis))
        body_mm = os.path.join(tmp, "body_mm.obj")
        write_obj(body_mm, sent, faces)
        rig_dir = os.path.join(tmp, "rig")
        subprocess.run([args.client, "transfer-rig", "--server",
                        server.address, "--target", body_mm,
                        "--target-units", "mm", "--out", rig_dir],
                       check=True)
        # The body: below 5.3 dm, under the head region's lower edge (5.41
        # dm in the registration line, tests/tool/whole_body_test.sh).
        below = [v for v in range(len(basis) // 3) if basis[3 * v + 1] < 5.3]
        worst = 0.0
        for name in names:
            key = key_positions(body, name)
            ref = [c / 100.0 for c in
                   read_obj_positions(os.path.join(rig_dir, name + ".obj"))]
            worst = max(worst, max_diff(key, ref))
            for v in below:
                check(all(key[3 * v + a] == basis[3 * v + a]
                          for a in range(3)),
                      "%s moves body vertex %d (y %.4f dm)" %
                      (name, v, basis[3 * v + 1]))
        still = len(below)
        # 1e-5 dm = 1e-3 mm: float32 keys and displacements.
        check(worst < 1e-5, "whole-body keys differ from nfdt-client by "
              "%g dm" % worst)
        check(still > 8000, "only %d vertices below the head" % still)
        print("whole body: %d keys on %d vertices in %.1f s, max |add-on - "
              "nfdt-client| = %.3g dm, %d body vertices still in every key" %
              (len(names), len(positions) // 3, seconds, worst, still))
    finally:
        server.stop()
        shutil.rmtree(tmp, ignore_errors=True)


def _keyed_shape(obj, frame):
    """Positions of the retarget key that is on at `frame`."""
    block = obj.data.shape_keys.key_blocks["nfdt_f%04d" % frame]
    others = [b for b in obj.data.shape_keys.key_blocks
              if b.name.startswith("nfdt_f") and b != block]
    check(abs(block.value - 1.0) < 1e-6, "key of frame %d is off" % frame)
    check(all(abs(b.value) < 1e-6 for b in others),
          "other retarget keys on at frame %d" % frame)
    return key_positions(obj, block.name)


def main():
    args = parse_args()
    install_addon(args.zip)
    if args.draco_decode:
        test_draco_against_libdraco(args.draco_decode)
    test_server_down_report()
    if args.server:
        check(args.model and os.path.exists(args.model),
              "--server needs --model MODEL, an existing model file")
        test_service(args)
        if args.default_model:
            test_whole_body(args)
    print("ALL PASSED")


try:
    main()
except SystemExit:
    raise
except BaseException:
    traceback.print_exc()
    sys.exit(1)
