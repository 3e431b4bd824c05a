"""CAD edges along trim loops: where a trimmed face's boundary runs on another face.

A trimmed face's loops (PatchSet loops, in the face's (u, v)) are its pcurves flattened by
subdivision, so their vertices lie on the pcurves: on the CAD edges, to the model's own accuracy.
Each vertex is evaluated exactly on its face's patch and projected (Gauss-Newton, closest point)
onto the patches of the object's other faces; where it lies within the tolerance of one, the two
faces share an edge there. The vertices are the samples (the chords between them leave the edge by
up to the flattening tolerance, too far for a round-off measure). An edge between two trimmed faces
is taken from the loops of the face with the lower index, an edge with an untrimmed face from the
trimmed one's (seams.find_seams compares the patch sides of untrimmed faces).
"""
import numpy as np

from . import bezier


def project_to_patch(cp, X, iterations=12, grid=8):
    """The patch parameters (s, t) nearest each point X (n, 3) and the distance: the nearest of a
    (grid + 1)^2 sample grid, then Gauss-Newton on (P - X).P_u = (P - X).P_v = 0 in [0, 1]^2."""
    g = np.linspace(0.0, 1.0, grid + 1)
    gu, gv = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    G = bezier.evaluate(cp, gu, gv)
    k = np.argmin(np.linalg.norm(X[:, None, :] - G[None], axis=2), axis=1)
    s, t = gu[k], gv[k]
    for _ in range(iterations):
        p, pu, pv = bezier.derivatives(cp, s, t)
        r = p - X
        a, b, c = (np.einsum("ij,ij->i", x, y) for x, y in ((pu, pu), (pu, pv), (pv, pv)))
        f, h = np.einsum("ij,ij->i", r, pu), np.einsum("ij,ij->i", r, pv)
        det = np.where(np.abs(a * c - b * b) > 0, a * c - b * b, 1e-300)
        s = np.clip(s - (c * f - b * h) / det, 0.0, 1.0)
        t = np.clip(t - (a * h - b * f) / det, 0.0, 1.0)
    return s, t, np.linalg.norm(bezier.evaluate(cp, s, t) - X, axis=1)


def _loop_vertices(ps, f):
    """Face f's loop vertices as (patch, s, t, loop index) arrays (the patch whose domain holds
    each; vertices in none are dropped)."""
    loops = ps.loops_of_face(f)
    uv = np.concatenate(loops)
    which = np.concatenate([np.full(len(lp), i) for i, lp in enumerate(loops)])
    patch = np.full(len(uv), -1)
    s, t = np.zeros(len(uv)), np.zeros(len(uv))
    for p in np.nonzero(ps.face == f)[0]:
        u0, u1, v0, v1 = ps.domain[p]
        eps = 1e-12 * max(u1 - u0, v1 - v0)
        inside = ((patch < 0) & (uv[:, 0] >= u0 - eps) & (uv[:, 0] <= u1 + eps) &
                  (uv[:, 1] >= v0 - eps) & (uv[:, 1] <= v1 + eps))
        patch[inside] = p
        s[inside] = np.clip((uv[inside, 0] - u0) / (u1 - u0), 0.0, 1.0)
        t[inside] = np.clip((uv[inside, 1] - v0) / (v1 - v0), 0.0, 1.0)
    keep = patch >= 0
    return patch[keep], s[keep], t[keep], which[keep]


def trim_pieces(ps, tol):
    """The samples of the CAD edges along trim loops: a list of (p, q, s_p, t_p, s_q, t_q,
    length) with p on the trimmed face whose loop gives the samples, q on the other face, the
    parameters arrays and the length of the loop's run along the other face."""
    face_key = ps.surface_face
    box = []
    for q in range(ps.n):
        lo, hi = bezier.bounds(ps.control_points(q))
        box.append((lo - tol, hi + tol))
    out = []
    for f in range(ps.nfaces):
        mine = np.nonzero(ps.face == f)[0]
        if not len(mine):
            continue
        patch, s, t, loop = _loop_vertices(ps, f)
        if not len(patch):
            continue
        X = np.empty((len(patch), 3))
        for p in np.unique(patch):
            X[patch == p] = bezier.evaluate(ps.control_points(p), s[patch == p], t[patch == p])
        me, obj = face_key[mine[0]], ps.object_index[mine[0]]
        best = np.full(len(X), np.inf)
        other = np.full(len(X), -1)
        sq, tq = np.zeros(len(X)), np.zeros(len(X))
        for q in range(ps.n):
            if ps.object_index[q] != obj or face_key[q] == me or (
                    ps.face[q] >= 0 and face_key[q] < me):
                continue
            lo, hi = box[q]
            near = np.nonzero(np.all((X >= lo) & (X <= hi), axis=1))[0]
            if not len(near):
                continue
            a, b, d = project_to_patch(ps.control_points(q), X[near])
            take = (d <= tol) & (d < best[near])
            idx = near[take]
            best[idx], other[idx], sq[idx], tq[idx] = d[take], q, a[take], b[take]
        # the loop's length along each other face: consecutive vertices of one loop on it
        okey = np.where(other >= 0, face_key[np.maximum(other, 0)], -1)
        run = (loop[1:] == loop[:-1]) & (okey[1:] == okey[:-1]) & (okey[1:] >= 0)
        seg = np.linalg.norm(np.diff(X, axis=0), axis=1)
        length = {g: float(seg[run & (okey[1:] == g)].sum()) for g in np.unique(okey[okey >= 0])}
        for p in np.unique(patch):
            for q in np.unique(other[(patch == p) & (other >= 0)]):
                sel = (patch == p) & (other == q)
                out.append((int(p), int(q), s[sel], t[sel], sq[sel], tq[sel],
                            length.pop(face_key[q], 0.0)))  # the face pair's first piece
    return out
