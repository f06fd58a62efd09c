"""Renders a white furnace with Mitsuba 3 twice: a sphere of Mitsuba's own
``roughconductor`` (single scattering: it darkens) and one of multibounce's ``cui2023``
(every bounce: it vanishes into the background), and writes both as EXR.

    pip install mitsuba==3.9.* dist/multibounce-*.whl
    python bindings/python/examples/mitsuba_furnace.py
"""

import mitsuba as mi

mi.set_variant("scalar_rgb")

import multibounce.mitsuba  # noqa: E402

multibounce.mitsuba.register()


def scene(bsdf):
    return mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 64},
        "sensor": {
            "type": "perspective",
            "fov": 30,
            "to_world": mi.ScalarTransform4f().look_at(origin=[0, -4, 0], target=[0, 0, 0], up=[0, 0, 1]),
            "film": {"type": "hdrfilm", "width": 64, "height": 64},
            "sampler": {"type": "independent", "sample_count": 32},
        },
        "emitter": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}},
        "sphere": {"type": "sphere", "bsdf": bsdf},
    })


for name, bsdf in [
    ("roughconductor", {"type": "roughconductor", "alpha": 1.0, "material": "none", "distribution": "ggx"}),
    ("cui2023", {"type": "multibounce", "model": "cui2023", "alpha": 1.0, "material": "none", "distribution": "ggx"}),
]:
    image = mi.render(scene(bsdf))
    mi.util.write_bitmap(f"furnace_{name}.exr", image)
    print(f"wrote furnace_{name}.exr")
