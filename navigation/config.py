"""The one configuration file, ``mailbot.toml``: every key, its default and what it means.

Each section is a frozen dataclass whose fields carry their documentation; :func:`default_toml`
writes the documented defaults (the file ``mailbot.toml`` at the top of the repository is that
output), and :func:`load_config` reads a file, checking every section, key and value type
before anything runs. Command-line flags override what the file says.
"""

import tomllib
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mbase_driver.config import BaseConfig, SimBoardConfig
from navigation._validate import at_most, positive, whole
from navigation.errors import ConfigError
from navigation.mission.control import ControlParams
from navigation.mission.params import FusionParams, MissionParams

if TYPE_CHECKING:
    from texture.imagefile import ImageLimit

__all__ = [
    "Config",
    "DaemonConfig",
    "IoConfig",
    "RecordConfig",
    "TextureConfig",
    "default_toml",
    "load_config",
    "override",
]


# texture.features.FEATURE_SETS's names: a set name is taken without importing the texture
# package (NumPy) for every command; a list of feature names is checked by that package
_FEATURE_SET_NAMES = ("thesis", "full")


# [texture]'s counts, each with its largest sensible value (84 features in the full set)
_TEXTURE_COUNTS = {
    "block_px": 4096,
    "levels": 256,
    "distance_px": 1024,
    "k": 1000,
    "top_1d": 84,
    "top_2d": 84 * 83 // 2,
    "sfs_max": 84,
    "select_features": 84,
    "folds": 1000,
}


def _doc(default: Any, doc: str) -> Any:
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class TextureConfig:
    """[texture]: the texture classifier of floor, ceiling and other surfaces."""

    block_px: int = _doc(32, "side of the square image blocks, one feature vector each (px)")
    levels: int = _doc(8, "grey levels Ng after histogram equalisation and quantisation")
    distance_px: int = _doc(1, "co-occurrence distance d (px)")
    features: str = _doc(
        "thesis", 'feature set: "thesis" (Table 5.4, 20 features), "full" (84), or names'
    )
    equalise: bool = _doc(True, "histogram-equalise each image before quantising")
    k: int = _doc(1, "neighbours that vote in kNN")
    top_1d: int = _doc(3, "best single features (by Bhattacharyya distance) to evaluate by LOO")
    top_2d: int = _doc(4, "best feature pairs to evaluate by LOO")
    sfs_max: int = _doc(5, "forward selection grows subsets up to this many features")
    select_features: int = _doc(2, "subset size that cross-validation selects in each fold")
    folds: int = _doc(10, "folds of stratified cross-validation")
    seed: int = _doc(0, "seed of the fold shuffling")
    confidence: float = _doc(0.95, "level of the confidence intervals")

    def __post_init__(self) -> None:
        _counts(self, _TEXTURE_COUNTS)
        if self.block_px < 2:
            raise ConfigError(f"[texture] block_px = {self.block_px}: use at least 2")
        if not 2 <= self.levels <= 256:
            raise ConfigError(f"[texture] levels = {self.levels}: use 2 to 256")
        if self.folds < 2:
            raise ConfigError(f"[texture] folds = {self.folds}: use at least 2")
        if not 0 < self.confidence < 1:
            raise ConfigError(f"[texture] confidence = {self.confidence}: use a value in (0, 1)")
        if self.seed < 0:
            raise ConfigError(f"[texture] seed = {self.seed}: use a non-negative integer")
        if self.features not in _FEATURE_SET_NAMES:  # names: checked by the texture package
            from texture.errors import FeatureNameError
            from texture.features import resolve_features

            try:
                resolve_features(self.features)
            except FeatureNameError as err:
                raise ConfigError(f"[texture] features = {self.features!r}: {err}") from None


# OpenCV's own ceiling (CV_IO_MAX_IMAGE_PIXELS): it decodes nothing larger, whatever the key
_OPENCV_MAX_PIXELS = 1 << 30


@dataclass(frozen=True)
class IoConfig:
    """[io]: reading image files."""

    # the reader's default (texture.imagefile.DEFAULT_LIMIT; a test keeps them one), not
    # imported: the configuration loads without the image libraries
    max_image_pixels: int = _doc(
        50_000_000,
        "largest image read (width x height, px), refused before decoding: 50 Mpx holds a "
        "48 Mpx photograph (8000 x 6000) and decodes to 150 MB as BGR",
    )

    def __post_init__(self) -> None:
        _counts(self, {"max_image_pixels": _OPENCV_MAX_PIXELS})

    def image_limit(self) -> "ImageLimit":
        """The reader's limit, named as this key for its message."""
        from texture.imagefile import ImageLimit

        return ImageLimit(self.max_image_pixels, "[io] max_image_pixels")


@dataclass(frozen=True)
class DaemonConfig:
    """[daemon]: the onboard daemon (`mailbot serve`) and its trips."""

    tray_slots: int = _doc(4, "deliveries the robot carries on one trip (its tray's slots)")
    min_battery_v: float = _doc(
        11.5, "a trip starts only above this battery voltage (V; the MR5's pack is 12 V)"
    )
    confirm_input: int = _doc(
        0, "the base's digital input (0 or 1) wired to the recipient's confirmation button"
    )
    confirm_timeout_s: float = _doc(
        60.0, "no confirmation within this many seconds: not delivered, the mail comes back"
    )
    voice: str = _doc("es", "espeak-ng voice that announces the recipient at the door")

    def __post_init__(self) -> None:
        _counts(self, {"tray_slots": 16})
        for name, most in (("min_battery_v", 30.0), ("confirm_timeout_s", 3600.0)):
            value = positive(getattr(self, name), f"[daemon] {name}", error=ConfigError)
            at_most(value, f"[daemon] {name}", most, error=ConfigError)
        if not (isinstance(self.confirm_input, int) and self.confirm_input in (0, 1)):
            raise ConfigError(
                f"[daemon] confirm_input = {self.confirm_input!r}: use 0 or 1 (the base has two "
                "digital inputs)"
            )
        if not self.voice.strip() or not all(c.isalnum() or c in "-+_" for c in self.voice):
            raise ConfigError(
                f"[daemon] voice = {self.voice!r}: use an espeak-ng voice name such as es or "
                "es-419 (`espeak-ng --voices` lists them)"
            )


@dataclass(frozen=True)
class RecordConfig:
    """[record]: the runs' recordings (run.mcap)."""

    frames: str = _doc(
        "png",
        "how frames are stored: png (lossless: `mailbot replay` agrees to the pixel; about "
        "0.4 MB a frame) or jpeg (about ten times smaller; replayed decisions may differ)",
    )
    jpeg_quality: int = _doc(90, "JPEG quality of the frames with frames = jpeg, 1 to 100")

    def __post_init__(self) -> None:
        _counts(self, {"jpeg_quality": 100})
        if self.frames not in ("png", "jpeg"):
            raise ConfigError(f"[record] frames = {self.frames!r}: use png or jpeg")

    def options(self) -> dict[str, Any]:
        """The recording's options (:class:`navigation.record.writer.Recording`'s)."""
        return {"frames": self.frames, "jpeg_quality": self.jpeg_quality}


def _counts(section: Any, limits: dict[str, int]) -> None:
    """Each key of ``limits`` a whole number from 1 to its limit (ConfigError naming it)."""
    for name, most in limits.items():
        key = f"[{_section_name(type(section))}] {name}"
        at_most(
            whole(getattr(section, name), key, least=1, error=ConfigError), key, most, ConfigError
        )


@dataclass(frozen=True)
class Config:
    """All sections of mailbot.toml."""

    texture: TextureConfig = field(default_factory=TextureConfig)
    base: BaseConfig = field(default_factory=BaseConfig)
    sim_board: SimBoardConfig = field(default_factory=SimBoardConfig)
    mission: MissionParams = field(default_factory=MissionParams)
    control: ControlParams = field(default_factory=ControlParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    io: IoConfig = field(default_factory=IoConfig)
    daemon: DaemonConfig = field(default_factory=DaemonConfig)
    record: RecordConfig = field(default_factory=RecordConfig)

    def mission_params(self) -> MissionParams:
        """The mission's parameters with this file's [control] and [fusion]."""
        return replace(self.mission, control=self.control, fusion=self.fusion)


def _section_name(cls: type) -> str:
    for f in fields(Config):
        if f.type is cls or f.default_factory is cls:
            return f.name
    return cls.__name__


def _type_ok(value: Any, annotation: Any) -> bool:
    if annotation is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        return any(_type_ok(value, a) for a in typing.get_args(annotation))
    return isinstance(value, annotation)


_SCALARS = (bool, int, float, str)


def _keys(cls: type) -> list:
    """The fields of a section that the file can set: those with a scalar default (a nested
    section, like [mission]'s control, is a section of its own)."""
    out = []
    for f in fields(cls):
        default = f.default if f.default is not MISSING else f.default_factory()
        if isinstance(default, _SCALARS):
            out.append(f)
    return out


def _docs(cls: type) -> dict[str, str]:
    """Each field's documentation: its ``doc`` metadata, else its line in the class
    docstring's ``Attributes:`` block (``name: text``, or ``a, b: text`` for several)."""
    docs: dict[str, str] = {}
    names: list[str] = []
    inside = False
    for line in (cls.__doc__ or "").splitlines():
        text = line.strip()
        if text == "Attributes:":
            inside = True
            continue
        if not inside or not text:
            continue
        head, sep, rest = text.partition(": ")
        heads = [h.strip() for h in head.split(",")]
        if sep and all(h.isidentifier() for h in heads):
            names = heads
            for n in names:
                docs[n] = rest.strip()
        else:
            for n in names:
                docs[n] += " " + text
    for f in fields(cls):
        if "doc" in f.metadata:
            docs[f.name] = f.metadata["doc"]
    return docs


def _build(cls: type, table: dict[str, Any], where: str) -> Any:
    hints = typing.get_type_hints(cls)
    known = {f.name for f in _keys(cls)}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(
                f"{where}: unknown key {key!r}; known keys: {', '.join(sorted(known))}"
            )
        if not _type_ok(value, hints[key]):
            raise ConfigError(f"{where}: {key} = {value!r} should be of type {hints[key].__name__}")
    return cls(**table)


def load_config(path: Path | None = None) -> Config:
    """Read a configuration file; missing keys keep their defaults.

    Args:
        path: a TOML file, or None for the defaults.

    Raises:
        ConfigError: an unreadable file, bad TOML, an unknown section or key, a value of the
            wrong type or out of range; the message names the file, section and key.
    """
    if path is None:
        return Config()
    path = Path(path)
    try:
        with path.open("rb") as file:  # bytes: TOML is UTF-8, whatever the locale says
            data = tomllib.load(file)
    except OSError as err:
        raise ConfigError(
            f"{path}: cannot read the configuration ({err.strerror}); give the path of a TOML "
            "file (`mailbot config` prints one with every key)"
        ) from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 ({err.reason}); save the file as UTF-8") from err
    sections = {f.name: f for f in fields(Config)}
    built = {}
    for name, table in data.items():
        if name not in sections:
            raise ConfigError(
                f"{path}: unknown section [{name}]; known sections: {', '.join(sections)}"
            )
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: {name} must be a [{name}] table")
        cls = sections[name].default_factory
        try:
            built[name] = _build(cls, table, f"[{name}]")
        except ValueError as err:  # ConfigError, and the other packages' setting errors
            raise ConfigError(f"{path}: {err}") from err
    return Config(**built)


def override(section: Any, **values: Any) -> Any:
    """A copy of a section with the values that are not None replaced (command-line flags)."""
    return replace(section, **{k: v for k, v in values.items() if v is not None})


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def default_toml() -> str:
    """The defaults of every section and key as a commented TOML document."""
    lines = [
        "# mailbot configuration. Every key is optional; shown here with its default.",
        "# Use it with `mailbot --config FILE ...` or by setting MAILBOT_CONFIG=FILE.",
    ]
    for section in fields(Config):
        cls = section.default_factory
        summary = cls.__doc__.strip().split("\n\n")[0].replace("\n", " ")
        lines += [
            "",
            f"# [{section.name}]: {summary}" if not summary.startswith("[") else f"# {summary}",
            f"[{section.name}]",
        ]
        docs = _docs(cls)
        for f in _keys(cls):
            default = f.default if f.default is not MISSING else f.default_factory()
            lines.append(f"{f.name} = {_toml_value(default)}  # {docs.get(f.name, '')}")
    return "\n".join(lines) + "\n"
