"""Material presets: the scene-format materials (docs/scene_format.md, materials) a surfacer or a
lighting designer picks by name, in the workbench's study and in a batch's jobs file."""

# The presets the surfacers and lighting designers ask for. Grey clay: the modelling clay of a
# studio, nearly matte with a broad sheen; black car paint: a dark base with a clear coat that
# mirrors the tubes sharply (n = 20000 makes the paper's stripes crisp, as in its Fig. 10); matte
# floor: Lambertian; chrome: a near-mirror.
PRESETS = {
    "Grey clay": {"diffuse": [0.5, 0.5, 0.5], "specular": 0.02, "exponent": 20.0},
    "Black car paint": {"diffuse": [0.02, 0.02, 0.02], "specular": 0.05, "exponent": 20000.0},
    "Matte floor": {"diffuse": [0.4, 0.4, 0.4]},
    "Chrome": {"diffuse": [0.0, 0.0, 0.0], "specular": 0.9, "exponent": 1e5},
}
DEFAULT_PRESET = next(iter(PRESETS))  # the first: also the Study's DefaultMaterial enumeration's
