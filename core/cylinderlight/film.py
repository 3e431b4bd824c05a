"""The film: a render's pixels as its output channels (SCENE_FORMAT's channels): the light
averaged over each pixel's aa x aa samples (the box filter of the multi-scanning, cl_shade_image's
combine), geometric channels taken at the sample nearest the pixel centre."""
import numpy as np

from . import reflection


def box(a, aa):
    """Mean over each pixel's aa x aa samples, as the sum of aa x aa strided views (a few times
    faster than a mean over two strided axes)."""
    out = a[0::aa, 0::aa].astype(np.float64)
    for i in range(aa):
        for j in range(aa):
            if i or j:
                out += a[i::aa, j::aa]
    return out / (aa * aa)


def centre(a, aa):
    """The sample nearest the pixel centre (geometric channels are not averaged)."""
    return a[aa // 2::aa, aa // 2::aa]


def channels(scene, cam, aa, hits, lux, dif, spe):
    """The output channels (float32 (height, width) arrays named as in the EXR) of the pixels'
    illuminance lux (the mean over their samples that see a surface, NaN where none does) and
    radiance dif, spe ((height, width, 3), the means over their samples: cl_shade_image's
    pixels), and of the visibility pass's hits: radiance R, G, B and its diffuse and specular
    parts, illuminance, depth (in metres), normal, patch id, uv, and the reflection stripes'
    parameter."""
    patch = hits["patch"]
    rad = dif + spe
    ch = {}
    for i, c in enumerate("RGB"):
        ch[c] = rad[..., i]
        ch["diffuse." + c] = dif[..., i]
        ch["specular." + c] = spe[..., i]
    ch["illuminance.Y"] = lux
    cp = centre(patch, aa)
    ch["depth.Z"] = np.where(cp >= 0, centre(hits["depth"], aa) / scene.unit_m, np.inf)
    nrm = centre(hits["normal"], aa)
    uv = centre(hits["uv"], aa)
    for i, c in enumerate("XYZ"):
        ch["normal." + c] = np.where(cp >= 0, nrm[..., i], 0.0)
    ch["patch.id"] = cp.astype(np.float64)
    ch["uv.U"] = np.where(cp >= 0, uv[..., 0], 0.0)
    ch["uv.V"] = np.where(cp >= 0, uv[..., 1], 0.0)
    ch["stripe.S"] = reflection.stripe_samples(scene.rigs, cam, centre(hits["position"], aa),
                                               nrm)[0]
    return {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in ch.items()}
