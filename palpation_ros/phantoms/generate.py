"""Phantoms nobody tuned on: random blocks and domes with hard spherical inclusions, as YAML definitions.

``generate_definition(seed, index)`` draws one phantom in the format of ``config/phantoms/*.yaml``
(``phantom.Phantom`` loads it) from the ranges of ``config/phantom_generator.yaml``:

- a block or a dome of random size, at a random yaw and position with its whole top face (a block's
  face, a dome's cap) inside the follower's reach (``reach_x_m``, ``reach_y_m``, world), on the table (z = 0);
- one silicone layer of random Young's modulus through the whole thickness;
- no inclusion (``no_inclusion_share``) or 1..``max_inclusions`` hard spheres of random diameter
  under a random thickness of silicone, with gel below them;
- inclusion-free sites (``Site`` label 'none': places to palpate that have no inclusion under them).

Every site (inclusion or free) keeps its centre ``edge_margin_m`` inside the top face (a block's face,
a dome's cap) and ``min_separation_m`` from every other. Each is placed by rejection: diameter,
silicone over it and position drawn together until it fits (a dome's rim is thin, so the deep, large
ones land near its crown).

Phantom ``index`` of ``seed`` is drawn from its own generator, seeded by ``SeedSequence((seed, index))``:
the same whatever the count asked for. Lengths are rounded to 0.1 mm, the yaw to 1 mrad and the
modulus to 100 Pa before they are checked, so the file holds exactly what was checked.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from palpation_ros.config import check_positive, config_dir, from_params, node_params, read_params_file
from palpation_ros.phantoms.phantom import Phantom

PARAMS_FILE = "phantom_generator.yaml"
SECTION = "generate"
PLACEMENT_ATTEMPTS = 500  # draws per site before it is given up (an inclusion: an error; a free site: fewer sites)
LENGTH_DECIMALS = 4  # of a metre: lengths in the files are in 0.1 mm steps
LENGTH_STEP_M = 10.0 ** -LENGTH_DECIMALS
# Largest slope of h·(1 − ρ²)² (the dome, ρ = r / R) is this factor × h / R, at ρ = 1/√3.
DOME_SLOPE_FACTOR = 8.0 / (3.0 * np.sqrt(3.0))

RANGES = ("block_size_m", "block_thickness_m", "dome_radius_m", "dome_height_m", "dome_base_thickness_m",
          "dome_rim_m", "youngs_modulus_pa", "reach_x_m", "reach_y_m", "yaw_rad", "inclusion_diameter_m",
          "silicone_over_inclusion_m", "free_sites")


@dataclasses.dataclass(frozen=True)
class GeneratorConfig:
    """The ``generate`` section of ``config/phantom_generator.yaml`` (see that file for each value's reason).
    Each range is [low, high], drawn uniformly (``free_sites``: integers)."""

    dome_share: float = 0.5
    no_inclusion_share: float = 0.15
    max_inclusions: int = 3
    block_size_m: tuple = (0.10, 0.17)
    block_thickness_m: tuple = (0.03, 0.045)
    dome_radius_m: tuple = (0.055, 0.085)
    dome_height_m: tuple = (0.015, 0.03)
    dome_base_thickness_m: tuple = (0.01, 0.015)
    dome_rim_m: tuple = (0.005, 0.015)
    max_dome_slope_deg: float = 30.0
    youngs_modulus_pa: tuple = (35000.0, 65000.0)
    friction_coefficient: float = 0.3
    reach_x_m: tuple = (0.40, 0.65)
    reach_y_m: tuple = (-0.2, 0.2)
    yaw_rad: tuple = (-np.pi, np.pi)
    inclusion_diameter_m: tuple = (0.005, 0.015)
    silicone_over_inclusion_m: tuple = (0.003, 0.010)
    min_gel_below_m: float = 0.003
    edge_margin_m: float = 0.02
    min_separation_m: float = 0.03
    free_sites: tuple = (2, 4)
    grid_resolution_m: float = 0.001
    cloud_spacing_m: float = 0.002

    def __post_init__(self):
        for name in RANGES:
            value = getattr(self, name)
            if (not isinstance(value, tuple) or len(value) != 2 or not all(np.isfinite(v) for v in value)
                    or value[0] > value[1]):
                raise ValueError(f"GeneratorConfig: {name} must be [low, high] with low <= high, got {value!r}")
        positive_lows = {f"{name}[0]": getattr(self, name)[0] for name in RANGES
                         if name not in ("reach_x_m", "reach_y_m", "yaw_rad", "free_sites")}
        check_positive("GeneratorConfig", max_dome_slope_deg=self.max_dome_slope_deg,
                       friction_coefficient=self.friction_coefficient, edge_margin_m=self.edge_margin_m,
                       min_separation_m=self.min_separation_m, grid_resolution_m=self.grid_resolution_m,
                       cloud_spacing_m=self.cloud_spacing_m, min_gel_below_m=self.min_gel_below_m, **positive_lows)
        for name in ("dome_share", "no_inclusion_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"GeneratorConfig: {name} must be in [0, 1], got {getattr(self, name)}")
        if self.max_inclusions < 1 or self.free_sites[0] < 0:
            raise ValueError(f"GeneratorConfig: max_inclusions must be >= 1 and free_sites >= 0, got "
                             f"{self.max_inclusions} and {list(self.free_sites)}")
        if self.dome_height_m[0] > self.max_dome_height_m(self.dome_radius_m[0]):
            raise ValueError(f"GeneratorConfig: a {self.dome_radius_m[0]} m dome {self.dome_height_m[0]} m high is "
                             f"steeper than max_dome_slope_deg {self.max_dome_slope_deg}°")

    def max_dome_height_m(self, radius_m: float) -> float:
        """The tallest cap of ``radius_m`` whose slope stays within ``max_dome_slope_deg``."""
        return radius_m * np.tan(np.radians(self.max_dome_slope_deg)) / DOME_SLOPE_FACTOR

    @classmethod
    def load(cls, params_file: str | Path | None = None) -> "GeneratorConfig":
        params = node_params(read_params_file(params_file or config_dir() / PARAMS_FILE), SECTION)
        return from_params(cls, params, f"{SECTION} parameters")


def file_name(seed: int, index: int) -> str:
    return f"gen_s{seed}_{index:03d}.yaml"


def _length(value: float) -> float:
    return round(float(value), LENGTH_DECIMALS)


def _uniform_length(rng: np.random.Generator, bounds: tuple) -> float:
    """A length drawn in ``bounds``, rounded to 0.1 mm and kept in them."""
    return float(np.clip(_length(rng.uniform(*bounds)), *bounds))


class _Layout:
    """Where on ``phantom``'s top face a site may go (its shape, without inclusions yet), and the sites so far."""

    def __init__(self, config: GeneratorConfig, phantom: Phantom):
        self.config, self.phantom = config, phantom
        self.sites: list[np.ndarray] = []

    def surface_m(self, xy: np.ndarray) -> float:
        """Silicone thickness (m) over the base at phantom-frame ``xy``: the loader's own surface height,
        which its inclusion check uses."""
        return float(self.phantom._surface_height(xy[0], xy[1]))

    def draw_xy(self, rng: np.random.Generator) -> np.ndarray:
        """A point uniform over the top face shrunk by ``edge_margin_m``, rounded to 0.1 mm."""
        margin, dome = self.config.edge_margin_m, self.phantom.kind == "dome"
        hx, hy = self.phantom.top_half_extent_m - margin
        while True:
            x, y = _length(rng.uniform(-hx, hx)), _length(rng.uniform(-hy, hy))
            if abs(x) <= hx and abs(y) <= hy and (not dome or np.hypot(x, y) <= self.phantom.dome_radius_m - margin):
                return np.array([x, y])

    def apart(self, xy: np.ndarray) -> bool:
        return all(np.hypot(*(xy - other)) >= self.config.min_separation_m - 1e-9 for other in self.sites)


def _inclusion(rng: np.random.Generator, layout: _Layout, seed: int, index: int) -> dict:
    config = layout.config
    for _ in range(PLACEMENT_ATTEMPTS):
        diameter = _uniform_length(rng, config.inclusion_diameter_m)
        over = _uniform_length(rng, config.silicone_over_inclusion_m)
        xy = layout.draw_xy(rng)
        if layout.apart(xy) and over + diameter + config.min_gel_below_m <= layout.surface_m(xy) + 1e-9:
            layout.sites.append(xy)
            return {"label": f"{diameter * 1e3:.0f}mm", "center_xy_m": xy.tolist(),
                    "depth_m": round(over + diameter / 2, LENGTH_DECIMALS + 1), "diameter_m": diameter}
    raise ValueError(f"phantom {index} of seed {seed}: no place for inclusion {len(layout.sites) + 1} on a "
                     f"{layout.phantom.kind} {layout.phantom.size_m.tolist()} m after {PLACEMENT_ATTEMPTS} draws; widen the "
                     f"shape ranges or narrow min_separation_m / edge_margin_m in {PARAMS_FILE}")


def _free_site(rng: np.random.Generator, layout: _Layout) -> dict | None:
    for _ in range(PLACEMENT_ATTEMPTS):
        xy = layout.draw_xy(rng)
        if layout.apart(xy):
            layout.sites.append(xy)
            return {"label": "none", "center_xy_m": xy.tolist()}
    return None


def top_face_world_half_extent_m(kind: str, size_m, radius_m: float, yaw_rad: float) -> np.ndarray:
    """World (x, y) half-extent of the top face: a block's face at its yaw, a dome's cap (any yaw)."""
    if kind == "dome":
        return np.full(2, radius_m)
    c, s = abs(np.cos(yaw_rad)), abs(np.sin(yaw_rad))
    return np.array([c * size_m[0] + s * size_m[1], s * size_m[0] + c * size_m[1]]) / 2


def _position(rng: np.random.Generator, config: GeneratorConfig, half: np.ndarray, seed: int, index: int):
    """World (x, y) keeping a top face of world half-extent ``half`` inside the reach box."""
    low = np.array([config.reach_x_m[0], config.reach_y_m[0]]) + half
    high = np.array([config.reach_x_m[1], config.reach_y_m[1]]) - half
    if np.any(low > high):
        raise ValueError(f"phantom {index} of seed {seed}: a top face {np.round(2 * half, 4).tolist()} m across does "
                         f"not fit the reach box x {list(config.reach_x_m)}, y {list(config.reach_y_m)} m")
    # Rounded inwards, so that the rounded position still keeps the footprint inside.
    low = np.round(np.ceil(low / LENGTH_STEP_M) * LENGTH_STEP_M, LENGTH_DECIMALS)
    high = np.round(np.floor(high / LENGTH_STEP_M) * LENGTH_STEP_M, LENGTH_DECIMALS)
    return np.clip([_length(v) for v in rng.uniform(low, high)], low, high)


def generate_definition(seed: int, index: int, config: GeneratorConfig | None = None) -> dict:
    """Phantom ``index`` of ``seed``: a definition as ``config/phantoms/*.yaml`` hold (see the module docstring)."""
    if seed < 0 or index < 0:
        raise ValueError(f"the seed and the phantom's index must be >= 0, got seed {seed}, index {index}")
    config = config or GeneratorConfig.load()
    rng = np.random.default_rng(np.random.SeedSequence((seed, index)))
    kind = "dome" if rng.random() < config.dome_share else "block"
    if kind == "block":
        size = [_uniform_length(rng, config.block_size_m), _uniform_length(rng, config.block_size_m)]
        base = _uniform_length(rng, config.block_thickness_m)
        radius = height = 0.0
        shape = {"kind": kind, "size_m": size, "thickness_m": base}
    else:
        radius = _uniform_length(rng, config.dome_radius_m)
        heights = (config.dome_height_m[0], min(config.dome_height_m[1], config.max_dome_height_m(radius)))
        height = float(np.clip(_length(rng.uniform(*heights)), config.dome_height_m[0], heights[1]))
        base = _uniform_length(rng, config.dome_base_thickness_m)
        side = _length(2 * radius + 2 * _uniform_length(rng, config.dome_rim_m))
        size = [side, side]
        shape = {"kind": kind, "size_m": size, "thickness_m": base, "dome_radius_m": radius, "dome_height_m": height}
    yaw = round(float(rng.uniform(*config.yaw_rad)), 3)
    position = _position(rng, config, top_face_world_half_extent_m(kind, size, radius, yaw), seed, index)
    modulus = round(float(rng.uniform(*config.youngs_modulus_pa)), -2)
    definition = {
        "description": "",
        "pose": {"position_m": [float(position[0]), float(position[1]), 0.0], "yaw_rad": yaw},
        "shape": shape,
        "layers": [{"thickness_m": _length(base + height), "youngs_modulus_pa": modulus}],
        "friction_coefficient": config.friction_coefficient,
        "inclusions": [],
        "free_sites": [],
        "grid_resolution_m": config.grid_resolution_m,
        "cloud_spacing_m": config.cloud_spacing_m,
    }
    layout = _Layout(config, Phantom(file_name(seed, index), definition))
    count = 0 if rng.random() < config.no_inclusion_share else int(rng.integers(1, config.max_inclusions + 1))
    inclusions = definition["inclusions"] = [_inclusion(rng, layout, seed, index) for _ in range(count)]
    free_sites = definition["free_sites"]
    for _ in range(int(rng.integers(config.free_sites[0], config.free_sites[1] + 1))):
        site = _free_site(rng, layout)
        if site is None:
            break
        free_sites.append(site)
    described = ", ".join(f"{inc['diameter_m'] * 1e3:.1f} mm under {(inc['depth_m'] - inc['diameter_m'] / 2) * 1e3:.1f} mm"
                          for inc in inclusions) or "none"
    footprint = f"{size[0] * 1e3:.0f} x {size[1] * 1e3:.0f} mm" + (f", cap {radius * 1e3:.0f} mm radius "
                                                                   f"{height * 1e3:.0f} mm high" if kind == "dome" else "")
    definition["description"] = (f"Generated by palpation phantoms generate --seed {seed}, phantom {index}: {kind} "
                                 f"{footprint}, {modulus / 1e3:.1f} kPa; inclusions: {described}; "
                                 f"{len(free_sites)} free sites")
    return definition


HEADER = """\
# Generated by `palpation phantoms generate` (palpation_ros/phantoms/generate.py) from the ranges in
# config/phantom_generator.yaml: seed {seed}, phantom {index}, drawn from SeedSequence(({seed}, {index})).
# Phantom frame: origin at the centre of the base, z up; depth_m is from the surface to the inclusion's
# centre (the silicone over it is depth_m - diameter_m / 2); the inclusions are rigid spheres.
"""


def write_phantoms(seed: int, count: int, out_dir: str | Path, config: GeneratorConfig | None = None,
                   ) -> list[tuple[Path, Phantom]]:
    """Write phantoms 0..count−1 of ``seed`` to ``out_dir`` (``gen_s{seed}_{i:03d}.yaml``), each checked by
    the loader first; returns each file with its phantom."""
    if count < 1:
        raise ValueError(f"--count must be >= 1, got {count}")
    config = config or GeneratorConfig.load()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for index in range(count):
        definition = generate_definition(seed, index, config)
        path = out_dir / file_name(seed, index)
        phantom = Phantom(path.stem, definition, str(path))  # the loader's validation, before the file is written
        path.write_text(HEADER.format(seed=seed, index=index)
                        + yaml.safe_dump(definition, sort_keys=False, default_flow_style=None, width=1000))
        written.append((path, phantom))
    return written
