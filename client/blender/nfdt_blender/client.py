"""NFDT service client in plain Python (no bpy): what a DCC plug-in needs.

Blender's UI code calls this module; a Maya plug-in can use it as is. All
positions and displacements are flat float sequences x0 y0 z0 x1 ... in
millimetres; triangles are flat 0-based index triples. Every service error
arrives as ServiceError carrying the gRPC code name and the server's message.
"""

import os
import queue
import sys
import threading
from array import array

from . import draco


def _import_grpc():
    # Blender may run a bundled Python that cannot see Debian's
    # dist-packages (python3-grpcio, python3-protobuf): look there as well.
    try:
        import grpc  # noqa: F401
    except ImportError:
        for extra in ("/usr/lib/python3/dist-packages",):
            if os.path.isdir(extra) and extra not in sys.path:
                sys.path.append(extra)
        import grpc  # noqa: F401
    return grpc


grpc = _import_grpc()


def _import_generated():
    # The stubs generated at build time use top-level imports ("nfdt.v1",
    # "health_pb2"); the folder is on sys.path only while they load.
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                        "_generated")
    if not os.path.isdir(here):
        raise ImportError("nfdt_blender: generated stubs missing in %s; "
                          "install the add-on from the zip the build makes" %
                          here)
    sys.path.insert(0, here)
    try:
        from nfdt.v1 import nfdt_pb2, nfdt_pb2_grpc
        import health_pb2
        import health_pb2_grpc
    finally:
        sys.path.remove(here)
    return nfdt_pb2, nfdt_pb2_grpc, health_pb2, health_pb2_grpc


pb, pb_grpc, health_pb, health_grpc = _import_generated()

DEFAULT_ADDRESS = "127.0.0.1:50051"
_MAX_MESSAGE_BYTES = 256 << 20


class ServiceError(Exception):
    """A failed call: `code` is the gRPC code name (e.g. "NOT_FOUND"),
    `message` the server's text (or the transport's when unreachable)."""

    def __init__(self, code, message, address=""):
        super().__init__("%s: %s" % (code, message))
        self.code, self.message, self.address = code, message, address

    def __str__(self):
        where = "NFDT server %s: " % self.address if self.address else ""
        return "%s%s: %s" % (where, self.code, self.message)


def _service_error(error, address):
    if isinstance(error, grpc.RpcError) and hasattr(error, "code"):
        code = error.code()
        name = code.name if code is not None else "UNKNOWN"
        return ServiceError(name, error.details() or "", address)
    if isinstance(error, draco.DracoError):
        return ServiceError("INVALID_ARGUMENT", str(error), address)
    return ServiceError("UNKNOWN", str(error), address)


def decode_displacements(message):
    """Flat float array (#V * 3, millimetres) of an nfdt.v1.Displacements."""
    expected = 3 * message.vertices
    if message.encoding == pb.DISPLACEMENT_ENCODING_INT16:
        raw = array("h")
        raw.frombytes(message.data)
        scale = message.scale_mm
        values = array("f", (q * scale for q in raw))
    else:
        values = array("f")
        values.frombytes(message.data)
    if sys.byteorder != "little" and message.encoding != \
            pb.DISPLACEMENT_ENCODING_INT16:
        values.byteswap()
    if len(values) != expected:
        raise ServiceError(
            "DATA_LOSS", "displacements hold %d values, expected %d" %
            (len(values), expected))
    return values


class Info:
    """What GetInfo says about the server and its template rig."""

    def __init__(self, response):
        self.model_id = response.model_id
        self.template_vertices = response.template_vertices
        self.template_topology = response.template_topology
        self.shape_names = list(response.shape_names)
        self.server_version = response.server_version
        self.model_version = response.model_version
        self.device = response.device
        self.attention = response.attention
        self.max_in_flight = response.limits.max_in_flight or 8
        self.template_neutral = None
        if response.template_neutral_draco:
            self.template_neutral = draco.decode(
                response.template_neutral_draco)


class Client:
    """A connection to one nfdt-server. `token` (or $NFDT_TOKEN when None)
    goes out as `authorization: Bearer <token>` on every call."""

    def __init__(self, address=DEFAULT_ADDRESS, token=None, timeout_s=60.0):
        if token is None:
            token = os.environ.get("NFDT_TOKEN", "")
        self.address = address.strip() or DEFAULT_ADDRESS
        self.timeout_s = timeout_s
        self._metadata = ((("authorization", "Bearer " + token.strip()),)
                          if token.strip() else ())
        self._channel = grpc.insecure_channel(
            self.address,
            options=[("grpc.max_receive_message_length", _MAX_MESSAGE_BYTES),
                     ("grpc.max_send_message_length", _MAX_MESSAGE_BYTES)])
        self._stub = pb_grpc.RetargetingStub(self._channel)
        self._health = health_grpc.HealthStub(self._channel)

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, method, request, timeout_s=None):
        try:
            return method(request, metadata=self._metadata,
                          timeout=timeout_s or self.timeout_s)
        except grpc.RpcError as e:
            raise _service_error(e, self.address) from None

    def health(self, timeout_s=5.0):
        """"SERVING", "NOT_SERVING", ... of grpc.health.v1 (whole server)."""
        response = self._call(self._health.Check,
                              health_pb.HealthCheckRequest(service=""),
                              timeout_s)
        return health_pb.HealthCheckResponse.ServingStatus.Name(
            response.status)

    def info(self, include_template_neutral=False):
        response = self._call(
            self._stub.GetInfo,
            pb.GetInfoRequest(
                include_template_neutral=include_template_neutral))
        return Info(response)

    def register_target(self, positions, triangles, up="AUTO", front="AUTO",
                        face_sizes=()):
        """Registers a target neutral (positions in millimetres: the add-on
        converts with its "mm per unit"); `up` and `front` name its up axis
        and the axis its face looks along ("AUTO", "POSITIVE_Z", ...: the
        nfdt.v1 Axis names without AXIS_); `face_sizes`, when the mesh has
        polygons other than triangles, each polygon's corner count, with
        `triangles` holding each polygon as the fan of its first corner
        (neutral_face_sizes); returns (target_id, vertices)."""
        try:
            buffer = draco.encode_mesh(positions, triangles)
        except draco.DracoError as e:
            raise ServiceError("INVALID_ARGUMENT",
                               "target neutral: %s" % e) from None
        response = self._call(self._stub.RegisterTarget,
                              pb.RegisterTargetRequest(
                                  neutral_draco=buffer,
                                  target_units=pb.LENGTH_UNIT_MILLIMETRE,
                                  target_up=pb.Axis.Value("AXIS_" + up),
                                  target_front=pb.Axis.Value("AXIS_" + front),
                                  neutral_face_sizes=list(face_sizes)))
        return response.target_id, response.vertices

    def transfer_blendshapes(self, target_id, shapes=None, progress=None,
                             cancelled=None):
        """The template rig (or `shapes`: [(name, template positions)]) on
        the target: a list of (name, displacements from the target neutral).
        `progress(done, total)` is called per shape; `cancelled()` returning
        True stops the call (ServiceError CANCELLED)."""
        request = pb.TransferBlendshapesRequest(
            target_id=target_id,
            displacement_encoding=pb.DISPLACEMENT_ENCODING_FLOAT32)
        for name, positions in shapes or ():
            request.shapes.add(name=name,
                               positions_draco=draco.encode_point_cloud(
                                   positions))
        call = None
        result = []
        try:
            call = self._stub.TransferBlendshapes(
                request, metadata=self._metadata, timeout=self.timeout_s * 10)
            for response in call:
                result.append((response.name,
                               decode_displacements(response.displacements)))
                if progress:
                    progress(len(result), response.shape_count)
                if cancelled and cancelled():
                    call.cancel()
                    raise ServiceError("CANCELLED", "cancelled by the user",
                                       self.address)
        except grpc.RpcError as e:
            raise _service_error(e, self.address) from None
        return result

    def retarget_session(self, target_id, label="", max_in_flight=8):
        return RetargetSession(self, target_id, label, max_in_flight)

    def retarget(self, target_id, frames, label="", progress=None):
        """Blocking: `frames` is an iterable of (index, template positions);
        returns {index: displacements}."""
        session = self.retarget_session(target_id, label)
        session.start()
        count = 0
        for index, positions in frames:
            session.send(index, positions)
            count += 1
        session.finish()
        session.wait()
        if session.error:
            raise session.error
        if progress:
            progress(count, count)
        return session.results


_END = object()


class RetargetSession:
    """One Retarget stream run by a background thread. The caller (e.g. the
    UI thread that evaluates frames) send()s frames, then finish()es, and
    polls `answered` / `done`; cancel() ends the stream at once. Results
    (`results`: {index: displacements}) are complete only when done and
    `error` is None; frames answered before an error stay valid."""

    def __init__(self, client, target_id, label="", max_in_flight=8):
        self._client = client
        self._target_id = target_id
        self._label = label
        self._frames = queue.Queue()
        self._window = threading.Semaphore(max(1, max_in_flight))
        self._lock = threading.Lock()
        self._call = None
        self._cancelled = False
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name="nfdt-retarget")
        self.results = {}
        self.sent = 0
        self.error = None
        self.summary = None

    @property
    def answered(self):
        return len(self.results)

    @property
    def done(self):
        return self._done.is_set()

    def start(self):
        self._thread.start()

    def send(self, index, positions):
        """Queues one frame (never blocks); raises ServiceError when the
        positions cannot be encoded."""
        try:
            buffer = draco.encode_point_cloud(positions)
        except draco.DracoError as e:
            raise ServiceError("INVALID_ARGUMENT",
                               "frame %d: %s" % (index, e)) from None
        self.sent += 1
        self._frames.put(pb.RetargetRequest(
            frame=pb.Frame(index=int(index), positions_draco=buffer)))

    def finish(self):
        self._frames.put(_END)

    def cancel(self):
        with self._lock:
            self._cancelled = True
            if self._call is not None:
                self._call.cancel()
        self._frames.put(_END)
        self._window.release()

    def wait(self, timeout_s=None):
        return self._done.wait(timeout_s)

    def _requests(self):
        yield pb.RetargetRequest(start=pb.StreamStart(
            target_id=self._target_id, label=self._label,
            options=pb.RetargetOptions(
                displacement_encoding=pb.DISPLACEMENT_ENCODING_FLOAT32,
                frame_encoding=pb.FRAME_ENCODING_ABSOLUTE)))
        while True:
            item = self._frames.get()
            if item is _END or self._cancelled:
                break
            # Keep at most max_in_flight frames unanswered (flow control).
            self._window.acquire()
            if self._cancelled:
                break
            yield item
        if not self._cancelled:
            yield pb.RetargetRequest(end=pb.StreamEnd())

    def _run(self):
        try:
            call = self._client._stub.Retarget(
                self._requests(), metadata=self._client._metadata)
            with self._lock:
                self._call = call
                if self._cancelled:
                    call.cancel()
            for response in call:
                kind = response.WhichOneof("message")
                if kind == "frame":
                    self.results[response.frame.index] = decode_displacements(
                        response.frame.displacements)
                    self._window.release()
                elif kind == "end":
                    self.summary = response.end
            if not self._cancelled and len(self.results) != self.sent:
                self.error = ServiceError(
                    "DATA_LOSS", "stream ended after %d of %d frames" %
                    (len(self.results), self.sent), self._client.address)
        except grpc.RpcError as e:
            if self._cancelled:
                self.error = ServiceError("CANCELLED", "cancelled by the user",
                                          self._client.address)
            else:
                self.error = _service_error(e, self._client.address)
        except Exception as e:  # a decoding problem: report, never hang
            self.error = _service_error(e, self._client.address)
        finally:
            self._done.set()
