"""The C library's scene handle (cl_scene) made from a PatchSet."""
from . import _clib


class CScene:
    """Owns a cl_scene; the C side keeps its own copies of the arrays."""

    def __init__(self, patches):
        self.handle = None
        self.patches = patches
        self.handle = _clib.scene_create(patches)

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
