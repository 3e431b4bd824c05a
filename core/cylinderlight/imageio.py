"""Data files: multi-channel float EXR (OpenEXR), PNG (zlib, no extra dependency), JSON, each
written whole or not at all (and several together: written_together); the pictures themselves are
pictures.py's."""
import contextlib
import json
import os
import struct
import tempfile
import threading
import zlib

import numpy as np

from .outputs import check_image_names
from .pictures import auto_exposure_ev, radiance_picture


_staged = threading.local()  # the files of the innermost written_together block of a thread


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside `path`; on success it replaces `path` in one rename (at the
    end of the enclosing written_together block, if any), on error it is removed, so a reader
    never sees a half-written file."""
    path = os.path.abspath(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    # mkstemp makes the file private (0600); the result gets the permissions a file opened for
    # writing would have: the replaced file's, or those the umask allows (looked up first: a
    # path that cannot be looked up, a symlink loop, must not leave a temporary behind)
    mode = _mode_for(path)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(path)[1],
                               dir=os.path.dirname(path))
    os.close(fd)
    try:
        os.chmod(tmp, mode)
        yield tmp
        staged = getattr(_staged, "files", None)
        if staged is None:
            os.replace(tmp, path)
        else:
            staged.append((tmp, path))
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


@contextlib.contextmanager
def written_together():
    """A run's outputs as one: the files written inside the block stay in their temporaries
    until it ends without error, then all are renamed into place; after an error none is, and
    every file the run would have replaced is left as it was (a run whose PNG cannot be written
    leaves no EXR either)."""
    if getattr(_staged, "files", None) is not None:  # inside another block: part of its run
        yield
        return
    _staged.files = staged = []
    try:
        yield
    except BaseException:
        _discard(staged)
        raise
    finally:
        _staged.files = None
    for i, (tmp, path) in enumerate(staged):
        try:
            os.replace(tmp, path)
        except BaseException:
            _discard(staged[i:])
            raise


def _discard(staged):
    for tmp, _ in staged:
        with contextlib.suppress(OSError):
            os.remove(tmp)


def _mode_for(path):
    """The permission bits for a new file at path: an existing file's, else 0666 less the umask."""
    try:
        return os.stat(path).st_mode & 0o777
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def write_json(path, obj):
    with atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=1, allow_nan=False)
            f.write("\n")


def write_png(path, rgb):
    """Write an 8-bit RGB (H, W, 3) or grey (H, W) array as PNG."""
    a = np.ascontiguousarray(rgb, dtype=np.uint8)
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, c = a.shape
    color = {1: 0, 3: 2, 4: 6}[c]
    raw = b"".join(b"\x00" + a[y].tobytes() for y in range(h))

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data +
                struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, color, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(png)


def read_png(path):
    """Read an 8-bit non-interlaced PNG written by write_png (for tests and the viewer)."""
    with open(path, "rb") as f:
        data = f.read()
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, color = struct.unpack(">IIBB", body[:10])
            c = {0: 1, 2: 3, 6: 4}[color]
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * c)
    if np.any(raw[:, 0]):
        raise ValueError(f"{path}: PNG filters other than 'none' are not supported")
    return raw[:, 1:].reshape(h, w, c)


#: The EXR header attribute holding the exposure (EV at ISO 100) its PNG was tone-mapped with.
EXPOSURE_ATTRIBUTE = "cylinderlight.exposureEV"


def write_exr(path, channels, attributes=None):
    """Write float channels {name: (H, W) array} as one EXR (float32), whole or not at all;
    attributes: extra header attributes {name: float or str} (e.g. EXPOSURE_ATTRIBUTE)."""
    import OpenEXR  # from PyPI; imported here so the engine works without it for other outputs

    arrays = {name: np.ascontiguousarray(a, dtype=np.float32) for name, a in channels.items()}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update(attributes or {})
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, arrays) as f:
            try:
                f.write(tmp)
            except RuntimeError as e:  # OpenEXR's for an I/O error (a full disk)
                raise OSError(f"cannot write {path}: {str(e).splitlines()[0]}") from None


def read_exr(path, with_header=False):
    """Read every channel of an EXR into {name: float32 (H, W) array}; with_header: also return
    the header's attributes, ({channels}, {attribute: value})."""
    import OpenEXR

    with OpenEXR.File(path, separate_channels=True) as f:
        channels = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
        return (channels, dict(f.header())) if with_header else channels


def save_render(exr_path, png_path, channels, ev=None):
    """Write a render's channels as an EXR and/or its picture (radiance_picture) as a PNG at
    exposure `ev` (None: automatic), the EV stored in the EXR header (EXPOSURE_ATTRIBUTE) so that
    a viewer shows the PNG's picture. Returns the EV used. Refuses (OutputPathError) an EXR named
    .png or a PNG named .exr, before writing either."""
    check_image_names(("exr_path", exr_path), ("png_path", png_path))
    if ev is None:
        ev = auto_exposure_ev(np.stack([channels[c] for c in "RGB"], axis=-1))
    ev = float(np.float32(ev))  # the header's float is 32-bit: the PNG uses the EV it keeps
    if exr_path:
        write_exr(exr_path, channels, {EXPOSURE_ATTRIBUTE: float(ev)})
    if png_path:
        write_png(png_path, radiance_picture(channels, ev))
    return ev
