"""Blender side of the add-on: preferences, the sidebar panel, operators.

Everything that talks to the service is in client.py; this file converts
Blender data to flat millimetre arrays and back, and turns ServiceError into
Blender reports. The token lives in the add-on preferences (or $NFDT_TOKEN),
never in the .blend file.
"""

import os
import struct
import sys
from array import array

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty,
                       IntProperty, PointerProperty, StringProperty)

from . import client as nfdt_client
from .client import ServiceError

ADDON = __package__
TRANSFER_TAG = "nfdt_shape_keys"     # object property: keys made by transfer
RETARGET_TAG = "nfdt_retarget_keys"  # object property: keys made by retarget
CACHE_MODIFIER = "NFDT retarget cache"

# Runtime state shown by the panel; never saved in a .blend.
_state = {"status": "not connected", "info": None, "job": None}


def _prefs(context):
    return context.preferences.addons[ADDON].preferences


def make_client(context):
    prefs = _prefs(context)
    token = prefs.token or os.environ.get("NFDT_TOKEN", "")
    return nfdt_client.Client(prefs.server_address, token=token)


class NfdtPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    server_address: StringProperty(
        name="Server", default=nfdt_client.DEFAULT_ADDRESS,
        description="host:port of the nfdt-server")
    token: StringProperty(
        name="Token", subtype="PASSWORD", default="",
        description="Bearer token (kept in the preferences, not in the "
                    ".blend; empty: $NFDT_TOKEN)")

    def draw(self, context):
        self.layout.prop(self, "server_address")
        self.layout.prop(self, "token")


def _is_mesh(self, obj):
    return obj.type == "MESH"


# The nfdt.v1 Axis names (without AXIS_) the target axis settings offer.
_AXES = [("AUTO", "Auto", "Found from the mesh"),
         ("POSITIVE_X", "+X", ""), ("NEGATIVE_X", "-X", ""),
         ("POSITIVE_Y", "+Y", ""), ("NEGATIVE_Y", "-Y", "Blender's front"),
         ("POSITIVE_Z", "+Z", "Blender's up"), ("NEGATIVE_Z", "-Z", "")]


class NfdtSceneSettings(bpy.types.PropertyGroup):
    target: PointerProperty(
        type=bpy.types.Object, poll=_is_mesh, name="Target",
        description="Mesh that receives the retargeted animation")
    use_scene_range: BoolProperty(name="Scene range", default=True)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=30)
    output: EnumProperty(
        name="Result", default="SHAPE_KEYS",
        items=[("SHAPE_KEYS", "Shape keys",
                "One shape key per frame, keyed on at its frame"),
               ("CACHE", "PC2 cache",
                "A PC2 point cache played by a Mesh Cache modifier")])
    cache_path: StringProperty(
        name="Cache", subtype="FILE_PATH", default="//nfdt_retarget.pc2")
    target_up: EnumProperty(
        name="Up axis", default="AUTO", items=_AXES,
        description="The target's up axis in its local coordinates (Auto: "
                    "found from its neck; +Y when it has none)")
    target_front: EnumProperty(
        name="Face axis", default="AUTO", items=_AXES,
        description="The axis the target's face looks along (Auto: found "
                    "from the face's side; +Z when it has no neck)")
    mm_per_unit: FloatProperty(
        name="mm per unit", default=1.0, min=1e-6,
        description="Millimetres per Blender unit of the meshes' local "
                    "coordinates (the service works in millimetres)")


# ----------------------------------------------------------------- geometry

def _flat_co(collection, count, scale):
    values = array("f", bytes(12 * count))
    collection.foreach_get("co", values)
    if scale != 1.0:
        values = array("f", (v * scale for v in values))
    return values


def neutral_positions(obj, scale=1.0):
    """The object's neutral in millimetres: its basis shape key when it has
    shape keys, else its mesh vertices (object-local coordinates)."""
    mesh = obj.data
    keys = mesh.shape_keys
    if keys is not None and keys.reference_key is not None:
        return _flat_co(keys.reference_key.data, len(mesh.vertices), scale)
    return _flat_co(mesh.vertices, len(mesh.vertices), scale)


def mesh_faces(mesh):
    """The mesh's polygons as the service takes them: (triangles, sizes),
    each polygon the fan of its first corner's triangles in polygon order,
    and each polygon's corner count (empty when all are triangles), so the
    server registers the polygons themselves, as nfdt-client sends a mesh
    file's."""
    count = len(mesh.polygons)
    starts = array("i", bytes(4 * count))
    totals = array("i", bytes(4 * count))
    mesh.polygons.foreach_get("loop_start", starts)
    mesh.polygons.foreach_get("loop_total", totals)
    corners = array("i", bytes(4 * len(mesh.loops)))
    mesh.loops.foreach_get("vertex_index", corners)
    triangles = array("i")
    for start, total in zip(starts, totals):
        first = corners[start]
        for k in range(1, total - 1):
            triangles.extend((first, corners[start + k],
                              corners[start + k + 1]))
    sizes = list(totals) if any(t != 3 for t in totals) else []
    return triangles, sizes


def evaluated_positions(obj, depsgraph, scale=1.0):
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        return _flat_co(mesh.vertices, len(mesh.vertices), scale)
    finally:
        evaluated.to_mesh_clear()


def _shape_positions(neutral, displacement, inverse_scale):
    """Key positions in object units: `neutral` in object units plus the
    displacement (millimetres) scaled back, so a vertex the service does not
    move (a body below the neck) keeps its basis coordinates to the bit."""
    return array("f", (n + d * inverse_scale
                       for n, d in zip(neutral, displacement)))


def _remove_tagged_keys(obj, tag):
    """Removes the shape keys (and their animation curves) that an earlier
    run listed under `tag`; the artist's other keys stay."""
    names = list(obj.get(tag, []))
    keys = obj.data.shape_keys
    if keys is not None:
        action = keys.animation_data.action if keys.animation_data else None
        for name in names:
            block = keys.key_blocks.get(name)
            if block is None:
                continue
            if action is not None:
                path = 'key_blocks["%s"].value' % bpy.utils.escape_identifier(
                    name)
                for fcurve in [f for f in action.fcurves
                               if f.data_path == path]:
                    action.fcurves.remove(fcurve)
            obj.shape_key_remove(block)
    if tag in obj:
        del obj[tag]


def _ensure_basis(obj):
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)


def _add_key(obj, name, positions):
    block = obj.shape_key_add(name=name, from_mix=False)
    block.data.foreach_set("co", positions)
    return block


def _target_object(context):
    obj = context.active_object
    if obj is None or obj.type != "MESH":
        return None
    return obj


# ---------------------------------------------------------------- operators

class NFDT_OT_connect(bpy.types.Operator):
    """Check the server's health and fetch its template rig"""
    bl_idname = "nfdt.connect"
    bl_label = "Connect"

    def execute(self, context):
        try:
            with make_client(context) as c:
                status = c.health()
                info = c.info()
        except ServiceError as e:
            _state.update(status="error: %s" % e.message, info=None)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        _state.update(status=status, info=info)
        self.report({"INFO"}, "NFDT: %s, %d template shapes" %
                    (status, len(info.shape_names)))
        return {"FINISHED"}


class NFDT_OT_transfer_shape_keys(bpy.types.Operator):
    """Create one shape key per template shape on the active mesh (its
    current mesh is the neutral); replaces the keys an earlier run made"""
    bl_idname = "nfdt.transfer_shape_keys"
    bl_label = "Transfer shape keys"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _target_object(context) is not None

    def execute(self, context):
        obj = _target_object(context)
        if obj is None:
            self.report({"ERROR"}, "NFDT: select a mesh object as target")
            return {"CANCELLED"}
        scale = context.scene.nfdt.mm_per_unit
        neutral = neutral_positions(obj, scale)
        triangles, sizes = mesh_faces(obj.data)
        wm = context.window_manager
        wm.progress_begin(0, 1)
        try:
            with make_client(context) as c:
                target_id, _ = c.register_target(
                    neutral, triangles, context.scene.nfdt.target_up,
                    context.scene.nfdt.target_front, face_sizes=sizes)
                shapes = c.transfer_blendshapes(
                    target_id,
                    progress=lambda done, total: wm.progress_update(
                        done / max(total, 1)))
        except ServiceError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        # Everything arrived: only now touch the object.
        _remove_tagged_keys(obj, TRANSFER_TAG)
        _ensure_basis(obj)
        made = []
        basis = neutral_positions(obj)
        for name, displacement in shapes:
            made.append(_add_key(obj, name, _shape_positions(
                basis, displacement, 1.0 / scale)).name)
        obj[TRANSFER_TAG] = made
        obj["nfdt_target_id"] = target_id
        self.report({"INFO"}, "NFDT: %d shape keys on %s" %
                    (len(made), obj.name))
        return {"FINISHED"}


class RetargetJob:
    """One retarget run: evaluates the template per frame on the main thread
    (depsgraph), streams frames through a RetargetSession (background
    thread), and writes the result only once every frame is back."""

    def __init__(self, context, template, target):
        settings = context.scene.nfdt
        scene = context.scene
        if settings.use_scene_range:
            start, end = scene.frame_start, scene.frame_end
        else:
            start, end = settings.frame_start, settings.frame_end
        if end < start:
            raise ServiceError("INVALID_ARGUMENT",
                               "frame range %d..%d is empty" % (start, end))
        self.scene = scene
        self.template, self.target = template, target
        self.frames = list(range(start, end + 1))
        self.next = 0
        self.saved_frame = scene.frame_current
        self.scale = settings.mm_per_unit
        self.output = settings.output
        self.cache_path = bpy.path.abspath(settings.cache_path)
        self.neutral = neutral_positions(target, self.scale)
        self.basis = neutral_positions(target)  # object units
        self.client = make_client(context)
        try:
            self.info = self.client.info()
            triangles, sizes = mesh_faces(target.data)
            target_id, _ = self.client.register_target(
                self.neutral, triangles, settings.target_up,
                settings.target_front, face_sizes=sizes)
            self.session = self.client.retarget_session(
                target_id, label="blender %s -> %s" % (template.name,
                                                       target.name),
                max_in_flight=self.info.max_in_flight)
        except ServiceError:
            self.client.close()
            raise
        self.session.start()

    @property
    def progress(self):
        return self.session.answered / len(self.frames)

    def step(self, context, budget=4):
        """Evaluates and sends up to `budget` frames, keeping the send queue
        short; raises ServiceError on a bad frame or a failed stream."""
        if self.session.error is not None:
            raise self.session.error
        window = 2 * self.info.max_in_flight
        while (budget > 0 and self.next < len(self.frames) and
               self.session.sent - self.session.answered < window):
            frame = self.frames[self.next]
            self.scene.frame_set(frame)
            positions = evaluated_positions(
                self.template, context.evaluated_depsgraph_get(), self.scale)
            if len(positions) != 3 * self.info.template_vertices:
                raise ServiceError(
                    "INVALID_ARGUMENT",
                    "frame %d: %s has %d vertices, the server's template has "
                    "%d" % (frame, self.template.name, len(positions) // 3,
                            self.info.template_vertices))
            self.session.send(frame, positions)
            self.next += 1
            budget -= 1
            if self.next == len(self.frames):
                self.session.finish()

    @property
    def finished(self):
        return self.session.done

    def cancel(self):
        self.session.cancel()
        self.session.wait(5.0)
        self.close()

    def close(self):
        self.scene.frame_set(self.saved_frame)
        self.client.close()

    def apply(self):
        """Writes the complete result (raises the stream's error if any)."""
        if self.session.error is not None:
            raise self.session.error
        results = self.session.results
        inverse = 1.0 / self.scale
        if self.output == "CACHE":
            self._write_cache(results, inverse)
        else:
            self._write_keys(results, inverse)

    def _write_keys(self, results, inverse):
        obj = self.target
        _remove_tagged_keys(obj, RETARGET_TAG)
        _ensure_basis(obj)
        keys = obj.data.shape_keys
        if keys.animation_data is None:
            keys.animation_data_create()
        if keys.animation_data.action is None:
            keys.animation_data.action = bpy.data.actions.new(
                "%s NFDT retarget" % obj.name)
        action = keys.animation_data.action
        made = []
        for frame in self.frames:
            block = _add_key(obj, "nfdt_f%04d" % frame, _shape_positions(
                self.basis, results[frame], inverse))
            block.value = 0.0
            made.append(block.name)
            path = 'key_blocks["%s"].value' % bpy.utils.escape_identifier(
                block.name)
            fcurve = action.fcurves.new(path)
            points = [(frame - 1, 0.0), (frame, 1.0), (frame + 1, 0.0)]
            fcurve.keyframe_points.add(len(points))
            for point, (f, v) in zip(fcurve.keyframe_points, points):
                point.co = (f, v)
                point.interpolation = "CONSTANT"
            fcurve.update()
        obj[RETARGET_TAG] = made

    def _write_cache(self, results, inverse):
        n = len(self.neutral) // 3
        directory = os.path.dirname(self.cache_path)
        if directory:
            os.makedirs(directory, exist_ok=True)
        tmp = self.cache_path + ".tmp"
        with open(tmp, "wb") as f:
            f.write(b"POINTCACHE2\0" + struct.pack(
                "<iiffi", 1, n, float(self.frames[0]), 1.0, len(self.frames)))
            for frame in self.frames:
                values = _shape_positions(self.basis, results[frame],
                                          inverse)
                if sys.byteorder != "little":
                    values.byteswap()
                f.write(values.tobytes())
        os.replace(tmp, self.cache_path)
        mod = self.target.modifiers.get(CACHE_MODIFIER)
        if mod is None:
            mod = self.target.modifiers.new(CACHE_MODIFIER, "MESH_CACHE")
        mod.cache_format = "PC2"
        mod.filepath = self.cache_path
        mod.frame_start = float(self.frames[0])
        mod.play_mode = "SCENE"


def _retarget_objects(context):
    template = context.active_object
    target = context.scene.nfdt.target
    if template is None or template.type != "MESH":
        raise ServiceError("INVALID_ARGUMENT",
                           "make the animated template mesh active")
    if target is None:
        raise ServiceError("INVALID_ARGUMENT",
                           "choose a target mesh in the NFDT panel")
    if target == template:
        raise ServiceError("INVALID_ARGUMENT",
                           "the target must differ from the template")
    return template, target


class NFDT_OT_retarget(bpy.types.Operator):
    """Stream the active template's animation over the frame range onto the
    target (Esc cancels and leaves the target untouched)"""
    bl_idname = "nfdt.retarget"
    bl_label = "Retarget animation"
    bl_options = {"REGISTER", "UNDO"}

    _timer = None
    _job = None

    def _start(self, context):
        try:
            template, target = _retarget_objects(context)
            return RetargetJob(context, template, target)
        except ServiceError as e:
            self.report({"ERROR"}, str(e))
            return None

    def _fail(self, context, error):
        self._job.cancel()
        self.report({"ERROR"}, str(error))
        return {"CANCELLED"}

    def execute(self, context):
        # Blocking run (scripts, background mode): the same steps as modal.
        self._job = self._start(context)
        if self._job is None:
            return {"CANCELLED"}
        try:
            while not self._job.finished:
                self._job.step(context, budget=64)
                self._job.session.wait(0.01)
            self._job.apply()
        except ServiceError as e:
            return self._fail(context, e)
        self._job.close()
        self.report({"INFO"}, "NFDT: %d frames retargeted onto %s" %
                    (len(self._job.frames), self._job.target.name))
        return {"FINISHED"}

    def invoke(self, context, event):
        self._job = self._start(context)
        if self._job is None:
            return {"CANCELLED"}
        _state["job"] = self._job
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        return {"RUNNING_MODAL"}

    def _end_modal(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        _state["job"] = None

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            self._end_modal(context)
            job.cancel()
            self.report({"WARNING"}, "NFDT: retarget cancelled, nothing "
                        "written")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            job.step(context)
            if job.finished:
                job.apply()
                job.close()
                self._end_modal(context)
                self.report({"INFO"}, "NFDT: %d frames retargeted onto %s" %
                            (len(job.frames), job.target.name))
                return {"FINISHED"}
        except ServiceError as e:
            self._end_modal(context)
            return self._fail(context, e)
        context.window_manager.progress_update(100 * job.progress)
        context.workspace.status_text_set(
            "NFDT retarget: %d/%d frames (Esc cancels)" %
            (job.session.answered, len(job.frames)))
        return {"RUNNING_MODAL"}


class NFDT_PT_panel(bpy.types.Panel):
    bl_label = "NFDT"
    bl_idname = "NFDT_PT_panel"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "NFDT"

    def draw(self, context):
        layout = self.layout
        prefs = _prefs(context)
        settings = context.scene.nfdt
        box = layout.box()
        box.prop(prefs, "server_address")
        box.prop(prefs, "token")
        row = box.row()
        row.label(text="Status: %s" % _state["status"])
        row.operator(NFDT_OT_connect.bl_idname, text="", icon="FILE_REFRESH")
        info = _state["info"]
        if info is not None:
            col = box.column(align=True)
            col.label(text="Model %s (%s)" % (info.model_id[:12],
                                              info.device))
            col.label(text="Template: %d vertices, %d shapes" %
                      (info.template_vertices, len(info.shape_names)))
            for name in info.shape_names[:12]:
                col.label(text="  " + name)
            if len(info.shape_names) > 12:
                col.label(text="  ... %d more" % (len(info.shape_names) - 12))
        layout.separator()
        layout.operator(NFDT_OT_transfer_shape_keys.bl_idname)
        layout.separator()
        col = layout.column()
        col.prop(settings, "target")
        col.prop(settings, "use_scene_range")
        if not settings.use_scene_range:
            row = col.row(align=True)
            row.prop(settings, "frame_start")
            row.prop(settings, "frame_end")
        col.prop(settings, "output")
        if settings.output == "CACHE":
            col.prop(settings, "cache_path")
        col.prop(settings, "mm_per_unit")
        row = col.row(align=True)
        row.prop(settings, "target_up")
        row.prop(settings, "target_front")
        col.operator(NFDT_OT_retarget.bl_idname)


_classes = (NfdtPreferences, NfdtSceneSettings, NFDT_OT_connect,
            NFDT_OT_transfer_shape_keys, NFDT_OT_retarget, NFDT_PT_panel)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.nfdt = PointerProperty(type=NfdtSceneSettings)


def unregister():
    del bpy.types.Scene.nfdt
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
