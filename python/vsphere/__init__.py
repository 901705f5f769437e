"""vsphere: decoupled visual servoing from the spherical projection of a set
of points (Hadj-Abdelkader, Mezouar, Martinet), for any central camera.

The Python face of the vsphere library: the same computations as the
``vsphere`` command line, NumPy arrays in and out, no CSV to parse.

- :func:`load_camera` reads any calibration file vsphere reads;
  :class:`Camera` projects points and lifts pixels to the unit sphere.
- :func:`homography_on_sphere` and :func:`decompose` are the paper's
  homography and decomposition stages (§III) on bearings you give.
- :class:`Pipeline` is every stage built on a desired view, stepped on
  observations you make, for loops you close yourself.
- :func:`simulate`, :func:`process`, :func:`render`, :func:`detect` and
  :func:`load_scenario` are the command line's runs.

Conventions are vsphere's (``src/conventions.rs``): pixel (0, 0) is the
centre of the top-left pixel; poses are 4 × 4 matrices named
``a_from_b`` mapping points of frame b into frame a; ``c*Mc``
(``desired_from_current``) is the current camera in the desired frame; the
screw is (v, ω) in the current camera frame, held for dt it moves the
camera by ``desired_from_next = desired_from_current @ exp(τ dt)``.

Errors raise :class:`ConfigError` (an invalid file or option: the command
line exits 2 on these) or :class:`VsphereError` (a run failed: exit 1),
with the command line's messages; arrays of the wrong shape raise
``ValueError``, of the wrong dtype ``TypeError``. Long calls release the
GIL.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _vsphere
from ._vsphere import MODELS, ConfigError, VsphereError

__all__ = [
    "MODELS",
    "Camera",
    "ConfigError",
    "Pipeline",
    "Run",
    "VsphereError",
    "decompose",
    "detect",
    "homography_on_sphere",
    "load_camera",
    "load_scenario",
    "process",
    "read_image",
    "render",
    "simulate",
]

__version__ = "0.1.0"

PathLike = Union[str, "os.PathLike[str]"]


def _float_rows(value: Any, columns: int, what: str) -> Tuple[np.ndarray, bool]:
    """``value`` as a C-contiguous (N, columns) float64 array, and whether it
    was a single row (columns,)."""
    array = np.asarray(value)
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{what}: expected numbers (float or int), got dtype {array.dtype}")
    single = array.ndim == 1 and array.shape[0] == columns
    if single:
        array = array[np.newaxis, :]
    if array.ndim != 2 or array.shape[1] != columns:
        raise ValueError(f"{what}: expected an (N, {columns}) array, got shape {array.shape}")
    return np.ascontiguousarray(array, dtype=np.float64), single


def _matrix(value: Any, size: int, what: str) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{what}: expected numbers (float or int), got dtype {array.dtype}")
    if array.shape != (size, size):
        raise ValueError(f"{what}: expected a ({size}, {size}) array, got shape {array.shape}")
    return np.ascontiguousarray(array, dtype=np.float64)


def _image(value: Any, what: str) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype != np.uint8:
        raise TypeError(
            f"{what}: expected a uint8 image, got dtype {array.dtype} "
            "(convert explicitly, e.g. np.clip(x, 0, 255).astype(np.uint8))"
        )
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))):
        raise ValueError(
            f"{what}: expected an (H, W) grey or (H, W, 3|4) RGB(A) image, got shape {array.shape}"
        )
    return np.ascontiguousarray(array)


def _toml_literal(value: Any, key: str) -> str:
    """``value`` as the TOML text ``simulate --set key=…`` takes."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise ValueError(f"{key} = {value}: overrides must be finite numbers")
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_literal(v, key) for v in value) + "]"
    if isinstance(value, Mapping):
        items = (f"{json.dumps(str(k))} = {_toml_literal(v, key)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"{key}: cannot write a {type(value).__name__} as a scenario value")


def _overrides(overrides: Optional[Mapping[str, Any]], keywords: Mapping[str, Any]) -> List[str]:
    """``key=value`` strings: dotted keys from ``overrides``, and keyword
    arguments with ``__`` for the dots (``sim__tol=1e-8`` is ``sim.tol``)."""
    pairs = list((overrides or {}).items())
    pairs += [(key.replace("__", "."), value) for key, value in keywords.items()]
    return [f"{key}={_toml_literal(value, key)}" for key, value in pairs]


def _path(value: PathLike, what: str) -> str:
    if not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{what}: expected a path (str or os.PathLike), got {type(value).__name__}")
    return os.fspath(value)


class Camera:
    """A calibrated central camera of any model vsphere knows (``MODELS``).

    Use :func:`load_camera`; ``project`` and ``lift`` take one row or an
    (N, ·) array. Rows without a pixel or a ray come back as NaN:
    ``project`` of a point behind the camera or beyond the model's valid
    region, ``lift`` of a pixel outside the image region the model inverts
    (``valid`` gives the mask).
    """

    __slots__ = ("_native",)

    def __init__(self, native: "_vsphere.Camera") -> None:
        self._native = native

    @property
    def model(self) -> str:
        """The model's name, as ``model = "…"`` in a vsphere calibration file."""
        return self._native.model

    @property
    def width(self) -> int:
        """Image width (px)."""
        return self._native.width

    @property
    def height(self) -> int:
        """Image height (px)."""
        return self._native.height

    @property
    def parameters(self) -> Dict[str, float]:
        """The intrinsic parameters by name, in the model's order."""
        return self._native.parameters

    @property
    def sees_only_ahead(self) -> bool:
        """Whether every point the camera sees has Z > 0."""
        return self._native.sees_only_ahead

    def project(self, points: Any) -> np.ndarray:
        """Pixels (N, 2) of points (N, 3) in the camera frame (m); NaN rows
        for points without a pixel."""
        array, single = _float_rows(points, 3, "points")
        pixels = self._native.project(array)
        return pixels[0] if single else pixels

    def lift(self, pixels: Any) -> np.ndarray:
        """Unit rays (N, 3) in the camera frame through pixels (N, 2); NaN
        rows for pixels without a ray."""
        array, single = _float_rows(pixels, 2, "pixels")
        rays = self._native.lift(array)
        return rays[0] if single else rays

    def valid(self, pixels: Any) -> np.ndarray:
        """Boolean mask (N,): the pixels that have a ray."""
        array, single = _float_rows(pixels, 2, "pixels")
        mask = self._native.valid(array)
        return mask[0] if single else mask

    def __repr__(self) -> str:
        return repr(self._native)


def load_camera(path: PathLike) -> Camera:
    """The camera of a calibration file in any format vsphere reads: vsphere
    TOML (every model), Kalibr camchain, OpenCV omnidir or fisheye YAML,
    basalt JSON, ROS camera_info."""
    return Camera(_vsphere.load_camera(_path(path, "path")))


def homography_on_sphere(current: Any, desired: Any, refine_steps: int = 0) -> np.ndarray:
    """H (3, 3) with S ∝ H S* for matching bearings S = ``current[i]`` and
    S* = ``desired[i]`` (N ≥ 4 rows, each made unit), normalised (middle
    singular value 1) and signed (Σ Sᵀ H S* > 0) as the homography stage
    computes it; ``refine_steps`` Gauss–Newton steps on the angular error
    after the DLT (``[stages.homography] refine_steps``)."""
    current_rows, _ = _float_rows(current, 3, "current")
    desired_rows, _ = _float_rows(desired, 3, "desired")
    return _vsphere.homography_on_sphere(current_rows, desired_rows, int(refine_steps))


def decompose(
    homography: Any,
    desired: Any,
    current: Any,
    prior_normal: Sequence[float] = (0.0, 0.0, 1.0),
) -> Dict[str, Any]:
    """Every motion of H and the one the decomposition stage chooses.

    Returns the chosen motion's ``rotation_current_from_desired`` (cRc*),
    ``theta_u_current_from_desired``, ``translation_over_depth`` (ctc*/d*) and
    ``normal_desired`` (n*), with ``homography`` (as normalised),
    ``candidates`` (every motion, same keys), ``chosen`` (its index),
    ``margin_rad`` and ``cheiral``. ``prior_normal`` is
    ``[stages.decomposer] prior_normal``.
    """
    h = _matrix(homography, 3, "homography")
    desired_rows, _ = _float_rows(desired, 3, "desired")
    current_rows, _ = _float_rows(current, 3, "current")
    prior, _ = _float_rows(prior_normal, 3, "prior_normal")
    return _vsphere.decompose(h, desired_rows, current_rows, tuple(prior[0]))


def _observation(value: Any) -> Any:
    if isinstance(value, Mapping):
        points = {}
        for name, pixel in value.items():
            array = np.asarray(pixel)
            if array.dtype.kind not in "iuf" or array.shape != (2,):
                raise ValueError(f"observation[{name!r}]: expected a pixel (u, v), got {pixel!r}")
            points[name] = (float(array[0]), float(array[1]))
        return points
    return _image(value, "observation")


class Pipeline:
    """Every stage (lift, homography, decomposition, estimation options,
    features and law) built on a desired view, stepped on observations you
    make.

    ``Pipeline(config)`` takes a dict: ``camera`` (a :class:`Camera` or a
    calibration path), ``board`` (a board file), ``desired`` (the desired
    observation: a dict of pixels (u, v) by point name, or an image) and
    optionally ``stages`` (the ``[stages]`` table of a scenario, as a dict).
    :meth:`from_scenario` builds the stages of a scenario file on its
    desired view, as ``simulate`` does.
    """

    __slots__ = ("_native",)

    _KEYS = ("camera", "board", "desired", "stages")

    def __init__(self, config: Mapping[str, Any]) -> None:
        if not isinstance(config, Mapping):
            raise TypeError(f"config: expected a dict, got {type(config).__name__}")
        unknown = sorted(set(config) - set(self._KEYS))
        missing = [k for k in ("camera", "board", "desired") if k not in config]
        if unknown or missing:
            raise ValueError(
                f"config: keys {list(self._KEYS)} (stages optional); "
                f"unknown: {unknown}, missing: {missing}"
            )
        camera = config["camera"]
        if not isinstance(camera, Camera):
            camera = load_camera(camera)
        stages = config.get("stages")
        stages_json = None
        if stages is not None:
            if not isinstance(stages, Mapping):
                raise TypeError(f"config['stages']: expected a dict, got {type(stages).__name__}")
            stages_json = json.dumps(stages, allow_nan=False)
        self._native = _vsphere.Pipeline(
            camera._native,
            _path(config["board"], "config['board']"),
            _observation(config["desired"]),
            stages_json,
        )

    @classmethod
    def from_scenario(
        cls, path: PathLike, overrides: Optional[Mapping[str, Any]] = None, **keywords: Any
    ) -> "Pipeline":
        """The stages of the scenario at ``path`` on its desired view (the
        controller's camera model, its board and detector), after overrides
        as :func:`simulate` takes them."""
        pipeline = cls.__new__(cls)
        pipeline._native = _vsphere.Pipeline.from_scenario(
            _path(path, "path"), _overrides(overrides, keywords)
        )
        return pipeline

    @property
    def camera(self) -> Camera:
        """The camera the stages lift with."""
        return Camera(self._native.camera)

    @property
    def desired(self) -> Dict[str, np.ndarray]:
        """The desired view: each point's unit bearing (3,), by name."""
        return self._native.desired

    @property
    def pair(self) -> Optional[Tuple[str, str]]:
        """The law's virtual-sphere pair (P1, P2), or None."""
        return self._native.pair

    def step(self, observation: Any) -> Dict[str, Any]:
        """Every stage on one observation: a dict of pixels (u, v) by point
        name, or an image (uint8) in which the board is detected.

        Returns ``e``, ``s``, ``s_desired``, ``e_norm``, ``velocity`` (v, ω),
        ``v``, ``omega``, ``interaction`` (L̂), ``radius``, ``cond``, the
        chosen motion and every candidate (as :func:`decompose`),
        ``correspondences``, ``unliftable``, ``pair_predicted``, ``points``
        (the pixels used, by name) and ``timings`` (seconds per stage).
        Raises :class:`VsphereError` when the target is lost or a stage fails.
        """
        return self._native.step(_observation(observation))


class Run:
    """A finished simulation: ``log`` maps the column names of ``log.csv`` to
    arrays (float64 with NaN where the file has an empty cell, int64 for
    ``iter`` and ``points_seen``), ``summary`` is the dict of
    ``summary.json``."""

    __slots__ = ("log", "summary")

    def __init__(self, log: Dict[str, np.ndarray], summary: Dict[str, Any]) -> None:
        self.log = log
        self.summary = summary

    @property
    def status(self) -> str:
        """How the run ended: converged, settled, max-iterations, target-lost, …"""
        return self.summary["status"]

    def to_pandas(self) -> "Any":
        """``log`` as a pandas DataFrame (pandas must be installed)."""
        try:
            import pandas
        except ImportError as error:
            raise ImportError("Run.to_pandas needs pandas: pip install pandas") from error
        return pandas.DataFrame(self.log)

    def __repr__(self) -> str:
        return f"Run({self.summary['scenario']!r}, {self.status}, {self.summary['iterations']} iterations)"


def simulate(
    path: PathLike,
    out: Optional[PathLike] = None,
    overrides: Optional[Mapping[str, Any]] = None,
    **keywords: Any,
) -> Run:
    """Run the scenario at ``path`` as ``vsphere simulate`` runs it.

    Overrides are dotted keys (``overrides={"sim.tol": 1e-8}``) or keyword
    arguments with ``__`` for the dots (``sim__tol=1e-8``). With ``out``,
    every file of ``vsphere simulate --out`` is written there too. A run
    that stops on a fault returns normally: see ``Run.status``.
    """
    out_path = None if out is None else _path(out, "out")
    log, summary = _vsphere.simulate(_path(path, "path"), _overrides(overrides, keywords), out_path)
    return Run(log, summary)


def render(
    scenario: PathLike,
    pose: Any = "desired",
    overrides: Optional[Mapping[str, Any]] = None,
    **keywords: Any,
) -> np.ndarray:
    """The image (H, W) uint8 of a scenario's board as its observer renders
    it, from ``pose``: ``"desired"``, ``"start"``, ``"iter:N"`` (iteration N
    of its closed loop) or a 4 × 4 c*Mc (the camera in the desired frame)."""
    if not isinstance(pose, str):
        pose = _matrix(pose, 4, "pose")
    return _vsphere.render(_path(scenario, "scenario"), pose, _overrides(overrides, keywords))


def detect(image: Any, detector: Optional[Mapping[str, Any]] = None) -> List[Dict[str, Any]]:
    """Every AprilTag (tag36h11) in ``image`` (uint8, grey or colour), no
    board needed: ``id``, ``family``, ``corners`` (4, 2) in AprilTag's order
    and vsphere's pixel convention, ``centre``, ``decision_margin`` and
    ``hamming``, sorted by id, then by the first corner, as ``vsphere
    detect`` lists them. ``detector`` is a ``[stages.detector]`` table as a dict
    (``{"kind": "apriltag", "decimate": 1.0, ...}``)."""
    detector_json = None
    if detector is not None:
        settings = dict(detector)
        settings.setdefault("kind", "apriltag")
        detector_json = json.dumps(settings, allow_nan=False)
    return _vsphere.detect(_image(image, "image"), detector_json)


def read_image(path: PathLike) -> np.ndarray:
    """The image at ``path`` as 8-bit grey (H, W) uint8, read as ``vsphere
    process`` and ``vsphere detect`` read images: a JPEG as its luma
    channel, other colour images converted to luma, 16-bit ones scaled."""
    return _vsphere.read_image(_path(path, "path"))


def process(
    calibration: PathLike,
    board: PathLike,
    desired: PathLike,
    frames: PathLike,
    stages: Optional[PathLike] = None,
    topic: Optional[str] = None,
) -> Iterator[Dict[str, Any]]:
    """The frames of an image sequence (a folder, a glob such as
    ``'seq/*.png'``, a video file, or a ROS 2 recording: an ``.mcap`` file
    or a rosbag2 folder, read on ``topic``, needed only when it has several
    image topics), one dict per frame, as ``vsphere process --jsonl``
    writes its lines: ``frame``, ``t``, ``status``,
    ``tags``, ``e``, ``velocity``, ``s``, ``theta_u_current_from_desired``,
    ``normal_desired``, … Each frame is processed as the iterator reaches
    it; ``len()`` gives the frame count (a video's as its container
    announces it). Videos are decoded by the helper ``vsphere-opencv``
    (built with the command line), found through ``VSPHERE_OPENCV`` or on
    the PATH."""
    return _vsphere.Process(
        _path(calibration, "calibration"),
        _path(board, "board"),
        _path(desired, "desired"),
        _path(frames, "frames"),
        None if stages is None else _path(stages, "stages"),
        None if topic is None else str(topic),
    )


def load_scenario(
    path: PathLike, overrides: Optional[Mapping[str, Any]] = None, **keywords: Any
) -> Dict[str, Any]:
    """What a loop closed in Python needs of a scenario: ``name``,
    ``desired_from_start`` and ``desired_from_board`` (4 × 4),
    ``desired_depth``, ``board_points`` (each (3,) in the board frame, by
    name), ``true_camera`` and ``controller_camera`` (:class:`Camera`),
    ``dt``, ``tol`` and ``max_iterations``."""
    info = _vsphere.load_scenario(_path(path, "path"), _overrides(overrides, keywords))
    info["true_camera"] = Camera(info["true_camera"])
    info["controller_camera"] = Camera(info["controller_camera"])
    return info
