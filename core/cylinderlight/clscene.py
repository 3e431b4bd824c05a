"""The C library's scene handle (cl_scene) made from a PatchSet."""
from . import _clib
from ._clib import SceneDesc, ptr


class CScene:
    """Owns a cl_scene; the C side keeps its own copies of the arrays."""

    def __init__(self, patches):
        self.handle = None
        self.patches = patches
        ps = patches
        nfaces = ps.nfaces
        desc = SceneDesc(
            npatches=ps.n, degree=ptr(ps.degree.reshape(-1), _clib._I32),
            cp_offset=ptr(ps.cp_offset, _clib._I64), ncp=len(ps.cp), cp=ptr(ps.cp.reshape(-1)),
            domain=ptr(ps.domain.reshape(-1)), face=ptr(ps.face, _clib._I32), nfaces=nfaces,
            face_loop_offset=ptr(ps.face_loop_offset, _clib._I32),
            nloops=len(ps.loop_vertex_offset) - 1,
            loop_vertex_offset=ptr(ps.loop_vertex_offset, _clib._I32),
            loop_uv=ptr(ps.loop_uv.reshape(-1)))
        self.handle = _clib.scene_create(desc)

    def close(self):
        if getattr(self, "handle", None):
            _clib.scene_release(self.handle)
            self.handle = None

    def __del__(self):
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
