"""Independent references for the visibility tests: own .bpt reader, own Bernstein evaluation of
rational patches, ray casting against a dense tessellation (vectorised in numpy) refined by Newton's
method on the exact patch. Nothing here calls the engine's geometry code or the C library."""
import math

import numpy as np


def read_bpt(path):
    """Patches of a .bpt file as homogeneous arrays (du+1, dv+1, 4), weights 1."""
    tok = open(path).read().split()
    n, k, out = int(tok[0]), 1, []
    for _ in range(n):
        du, dv = int(tok[k]), int(tok[k + 1])
        k += 2
        m = (du + 1) * (dv + 1)
        xyz = np.array(tok[k:k + 3 * m], dtype=float).reshape(du + 1, dv + 1, 3)
        k += 3 * m
        out.append(np.concatenate([xyz, np.ones((du + 1, dv + 1, 1))], axis=2))
    return out


def _bern(n, t):
    t = np.asarray(t, dtype=float)[..., None]
    i = np.arange(n + 1)
    c = np.array([math.comb(n, j) for j in i], dtype=float)
    return c * t ** i * (1.0 - t) ** (n - i)


def _dbern(n, t):
    if n == 0:
        return np.zeros(np.shape(t) + (1,))
    b = _bern(n - 1, t)
    pad = np.zeros(np.shape(t) + (1,))
    return n * (np.concatenate([pad, b], -1) - np.concatenate([b, pad], -1))


def evaluate(cp, u, v):
    """P, dP/du, dP/dv of the rational patch cp at arrays u, v (each (..., 3))."""
    du, dv = cp.shape[0] - 1, cp.shape[1] - 1
    bu, bv, dbu, dbv = _bern(du, u), _bern(dv, v), _dbern(du, u), _dbern(dv, v)
    h = np.einsum('...i,...j,ijc->...c', bu, bv, cp)
    hu = np.einsum('...i,...j,ijc->...c', dbu, bv, cp)
    hv = np.einsum('...i,...j,ijc->...c', bu, dbv, cp)
    w = h[..., 3:]
    p = h[..., :3] / w
    return p, (hu[..., :3] - p * hu[..., 3:]) / w, (hv[..., :3] - p * hv[..., 3:]) / w


def sample_rays(cam, aa=1):
    """Sample rays written out from the cl_camera fields (origins, unit directions)."""
    ws, hs = cam.width * aa, cam.height * aa
    k = (cam.ortho_half_height if cam.ortho else cam.tan_half_fov_y) / (cam.height / 2.0)
    xs = ((np.arange(ws) + 0.5) / aa - cam.width / 2.0) * k
    ys = (cam.height / 2.0 - (np.arange(hs) + 0.5) / aa) * k
    f, r, u, e = (np.array(getattr(cam, n)[:]) for n in ("forward", "right", "up", "eye"))
    off = xs[None, :, None] * r + ys[:, None, None] * u
    if cam.ortho:
        return e + off, np.broadcast_to(f, off.shape)
    d = f + off
    return np.broadcast_to(e, d.shape), d / np.linalg.norm(d, axis=2, keepdims=True)


def _project(cam, aa, x):
    """Continuous sample coordinates (sx, sy) of points x (..., 3) in front of the camera."""
    f, r, u, e = (np.array(getattr(cam, n)[:]) for n in ("forward", "right", "up", "eye"))
    q = x - e
    zc, xc, yc = q @ f, q @ r, q @ u
    if not cam.ortho:
        xc, yc = xc / zc, yc / zc
    k = (cam.ortho_half_height if cam.ortho else cam.tan_half_fov_y) / (cam.height / 2.0)
    return (cam.width / 2.0 + xc / k) * aa - 0.5, (cam.height / 2.0 - yc / k) * aa - 0.5


def raycast_triangles(tri, cam, aa=1):
    """Nearest triangle of each sample ray: tri (T, 3, 3) in front of the camera. Returns
    (triangle index (-1 none), depth, barycentrics (b1, b2)) as flat arrays over the samples."""
    O, D = sample_rays(cam, aa)
    hs, ws = D.shape[:2]
    sx, sy = _project(cam, aa, tri)
    x0 = np.clip(np.floor(sx.min(1)) - 1, 0, ws - 1).astype(np.int64)
    x1 = np.clip(np.ceil(sx.max(1)) + 1, 0, ws - 1).astype(np.int64)
    y0 = np.clip(np.floor(sy.min(1)) - 1, 0, hs - 1).astype(np.int64)
    y1 = np.clip(np.ceil(sy.max(1)) + 1, 0, hs - 1).astype(np.int64)
    wx, wy = x1 - x0 + 1, y1 - y0 + 1
    cnt = wx * wy
    idx = np.repeat(np.arange(len(tri)), cnt)
    off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    px, py = x0[idx] + off % wx[idx], y0[idx] + off // wx[idx]
    o, d = O[py, px], D[py, px]
    v0, e1, e2 = tri[idx, 0], tri[idx, 1] - tri[idx, 0], tri[idx, 2] - tri[idx, 0]
    # Moller-Trumbore ray-triangle intersection
    pv = np.cross(d, e2)
    det = np.einsum('ij,ij->i', e1, pv)
    with np.errstate(divide='ignore', invalid='ignore'):
        inv = 1.0 / det
        tv = o - v0
        b1 = np.einsum('ij,ij->i', tv, pv) * inv
        qv = np.cross(tv, e1)
        b2 = np.einsum('ij,ij->i', d, qv) * inv
        t = np.einsum('ij,ij->i', e2, qv) * inv
    good = (np.abs(det) > 0) & (b1 >= -1e-9) & (b2 >= -1e-9) & (b1 + b2 <= 1 + 1e-9) & (t > 0)
    idx, px, py, t, b1, b2 = idx[good], px[good], py[good], t[good], b1[good], b2[good]
    pix = py * ws + px
    order = np.lexsort((t, pix))
    pix, first = np.unique(pix[order], return_index=True)
    sel = order[first]
    tid = np.full(hs * ws, -1)
    tid[pix] = idx[sel]
    depth = np.full(hs * ws, np.inf)
    depth[pix] = t[sel]
    bary = np.full((hs * ws, 2), np.nan)
    bary[pix, 0], bary[pix, 1] = b1[sel], b2[sel]
    return tid, depth, bary


def raycast(patches, cam, aa=1, grid=24, newton=10):
    """Reference visibility: nearest hit of each sample ray on a grid x grid tessellation of every
    patch (two triangles per cell), then Newton's method on the exact patch from that hit.

    Returns (patch id (-1 none), depth, uv, ok) arrays; ok is False where Newton did not converge
    inside the patch (such samples are left out of comparisons)."""
    O, D = sample_rays(cam, aa)
    hs, ws = D.shape[:2]
    g = np.linspace(0.0, 1.0, grid + 1)
    U, V = np.meshgrid(g, g, indexing='ij')
    tris, tuv, tpatch = [], [], []
    for p, cp in enumerate(patches):
        P = evaluate(cp, U, V)[0]
        uv = np.stack([U, V], -1)
        a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
        ua, ub, uc, ud = uv[:-1, :-1], uv[1:, :-1], uv[1:, 1:], uv[:-1, 1:]
        for t3, u3 in (((a, b, c), (ua, ub, uc)), ((a, c, d), (ua, uc, ud))):
            tris.append(np.stack(t3, -2).reshape(-1, 3, 3))
            tuv.append(np.stack(u3, -2).reshape(-1, 3, 2))
            tpatch.append(np.full(len(tris[-1]), p))
    tri, tuv, tpatch = np.concatenate(tris), np.concatenate(tuv), np.concatenate(tpatch)
    tid, depth, bary = raycast_triangles(tri, cam, aa)
    hit = tid >= 0
    pid = np.where(hit, tpatch[np.maximum(tid, 0)], -1)
    uv = np.full((hs * ws, 2), np.nan)
    tu = tuv[tid[hit]]
    b1, b2 = bary[hit, 0:1], bary[hit, 1:2]
    uv[hit] = (1.0 - b1 - b2) * tu[:, 0] + b1 * tu[:, 1] + b2 * tu[:, 2]
    ok = hit.copy()
    Of, Df = O.reshape(-1, 3), D.reshape(-1, 3)
    for p, cp in enumerate(patches):
        m = np.nonzero(pid == p)[0]
        if not len(m):
            continue
        u, v, tt = uv[m, 0].copy(), uv[m, 1].copy(), depth[m].copy()
        for _ in range(newton):
            P, Pu, Pv = evaluate(cp, u, v)
            F = P - Of[m] - tt[:, None] * Df[m]
            J = np.stack([Pu, Pv, -Df[m]], -1)
            step = np.linalg.solve(J, -F[..., None])[..., 0]
            u, v, tt = u + step[:, 0], v + step[:, 1], tt + step[:, 2]
        P = evaluate(cp, u, v)[0]
        res = np.linalg.norm(P - Of[m] - tt[:, None] * Df[m], axis=1)
        inside = (u > -1e-7) & (u < 1 + 1e-7) & (v > -1e-7) & (v < 1 + 1e-7)
        ok[m] = inside & (res < 1e-9 * (1 + np.abs(tt)))
        uv[m, 0], uv[m, 1], depth[m] = u, v, tt
    return (pid.reshape(hs, ws), depth.reshape(hs, ws), uv.reshape(hs, ws, 2), ok.reshape(hs, ws))


def interior(pid):
    """Samples whose 3x3 neighbourhood holds one patch id (not within one sample of a silhouette
    or a seam): a boolean array."""
    hs, ws = pid.shape
    pad = np.pad(pid, 1, constant_values=-2)
    same = np.ones(pid.shape, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= pad[1 + dy:1 + dy + hs, 1 + dx:1 + dx + ws] == pid
    return same
