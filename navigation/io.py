"""Files in and out at navigation's edges: reading images (through the one reader of image
files, :func:`texture.imagefile.read_image_file`), writing run folders whole or not at all, and
single output files the same way.

    image = read_image(path)                       # BGR uint8 (H, W, 3)
    grey = read_image(path, colour="grey")         # uint8 (H, W)

    new = NewRunFolder(Path("out/eval"), "eval positioning", inputs=[data])  # checked now
    with new as out:                               # out: a RunFolder in out/eval.partial-PID
        out.json("results.json", results)          # UTF-8, non-ASCII kept as it is
        out.text("report.md", markdown)
        out.image("annotated/view_0000.png", bgr)  # raises when OpenCV cannot write it
        out.figure("trials.png", fig)              # a matplotlib figure, closed afterwards
    new.final(out / "report.md")                   # out/eval/report.md, where it is now

    with new_file(Path("m.npz")) as tmp:           # written beside, renamed over m.npz
        model.save(tmp)

A run folder is written into ``NAME.partial-PID`` beside its target and renamed to ``NAME``
when the block ends without an error (an error removes it; a killed process leaves it, named
as what it is). A folder already at ``NAME`` is replaced only when it is an earlier run of the
same command, known by the marker file :data:`MARKER` in it; a folder that is not mailbot's,
a run of another command and a file are refused, before any work, and never deleted.

Every write failure is a :class:`~navigation.errors.DatasetWriteError` (also an ``OSError``)
that names the file and says what to do.
"""

import contextlib
import errno
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import cv2
import numpy as np

from navigation.errors import DatasetWriteError
from texture.imagefile import DEFAULT_LIMIT, ImageLimit, read_image_file, shown_name
from vision.camera import CameraModel
from vision.errors import ImageError

__all__ = [
    "MARKER",
    "NewRunFolder",
    "RunFolder",
    "check_out_file",
    "check_run_folder",
    "new_file",
    "read_image",
]

log = logging.getLogger(__name__)

MARKER = ".mailbot-run.json"
"""The file in every run folder that says mailbot wrote it, and which command."""

_TO_GREY = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}
_TO_BGR = {4: cv2.COLOR_BGRA2BGR}
_REMEDY = "check that the disk is not full and that you may write there, or give another folder"


def read_image(
    path: Path,
    camera: CameraModel | None = None,
    colour: Literal["bgr", "grey"] = "bgr",
    limit: ImageLimit = DEFAULT_LIMIT,
) -> np.ndarray:
    """An 8-bit image file as BGR uint8 (H, W, 3) or grey uint8 (H, W).

    Args:
        path: the image file: PNG, JPEG, BMP, TIFF, PGM or PPM (a name of any bytes).
        camera: if given, the image must have this camera model's size.
        colour: ``"bgr"`` (grey files are expanded, alpha dropped) or ``"grey"``.
        limit: the largest image decoded (the configuration's ``[io] max_image_pixels``).

    Raises:
        ImageFileError: a missing file, one that is not an image of those formats, truncated
            or damaged, not 8-bit or above the limit, naming the file
            (:func:`texture.imagefile.read_image_file`).
        ImageError: an image of another size than the camera model's.
    """
    image = read_image_file(path, limit)
    if colour == "grey":
        if image.ndim == 3:
            image = cv2.cvtColor(image, _TO_GREY[image.shape[2]])
    elif image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] in _TO_BGR:
        image = cv2.cvtColor(image, _TO_BGR[image.shape[2]])
    if camera is not None and (image.shape[1], image.shape[0]) != camera.size:
        raise ImageError(
            f"{shown_name(path)}: {image.shape[1]} x {image.shape[0]} px, but the camera model "
            f"is {camera.width_px} x {camera.height_px}; give the camera file of this camera "
            "and resolution (--camera)"
        )
    return image


@dataclass(frozen=True)
class RunFolder:
    """A folder that a run, an evaluation or a report is written into: created on
    construction (with its parents), every file in it written in one way. A command writes
    into the one :class:`NewRunFolder` gives it, so that the run appears whole or not at all.

    Names are relative to the folder and may hold subfolders (``"keyframes/00_centring.png"``),
    which are created as needed. A ``RunFolder`` is a frozen value (only its path), so it can
    be handed to worker processes.

    Args:
        path: the folder.

    Raises:
        DatasetWriteError: ``path`` is a file, or the folder cannot be created.
    """

    path: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        _make_folder(self.path)

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def folder(self, name: str) -> "RunFolder":
        """The subfolder ``name``, created."""
        return RunFolder(self.path / name)

    def text(self, name: str, text: str) -> Path:
        """Write ``text`` to the file ``name`` in UTF-8 (a file name that was not UTF-8, kept
        in ``text`` as surrogates, is written as ``\\udcff``: in JSON, the same string).

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        path = self._target(name)
        try:
            path.write_text(text, encoding="utf-8", errors="backslashreplace")
        except OSError as err:
            raise DatasetWriteError(f"{path}: cannot write ({err}); {_REMEDY}") from err
        return path

    def data(self, name: str, data: bytes) -> Path:
        """Write ``data`` as it is to the file ``name`` (a recording, a WAV file).

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        path = self._target(name)
        try:
            path.write_bytes(data)
        except OSError as err:
            raise DatasetWriteError(f"{path}: cannot write ({err}); {_REMEDY}") from err
        return path

    def move(self, name: str, source: Path) -> Path:
        """Move the finished file ``source`` into the folder as ``name`` (a recording written
        beside the run while it went on): renamed when on the same file system, else copied
        and then removed.

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the files, when it cannot be moved (``source`` is then
                where it was).
        """
        path = self._target(name)
        try:
            try:
                Path(source).replace(path)
            except OSError as err:
                if err.errno != errno.EXDEV:
                    raise
                shutil.copyfile(source, path)
                Path(source).unlink()
        except OSError as err:
            raise DatasetWriteError(
                f"{source}: cannot move it into the run as {path} ({err.strerror or err}); "
                f"{_REMEDY}"
            ) from err
        return path

    def json(self, name: str, data: Any, *, indent: int = 2, allow_nan: bool = False) -> Path:
        """Write ``data`` as one JSON document and a newline, UTF-8, non-ASCII characters as
        they are (names with accents stay readable).

        Args:
            name: the file.
            data: anything :func:`json.dumps` takes.
            indent: spaces per level.
            allow_nan: write NaN and infinities as JavaScript does (not strict JSON); when
                false they raise ``ValueError``.

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        text = json.dumps(data, indent=indent, ensure_ascii=False, allow_nan=allow_nan)
        return self.text(name, text + "\n")

    def image(self, name: str, image: np.ndarray) -> Path:
        """Write an image, encoded by OpenCV (the format from the name's suffix: PNG, JPEG,
        ...) and written by Python (``cv2.imwrite`` crashes on a name that is not UTF-8).

        Args:
            name: the file.
            image: uint8 grey (H, W) or BGR (H, W, 3).

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when OpenCV cannot encode it (an unknown
                suffix, an image it cannot take) or the file cannot be written.
        """
        path = self._target(name)
        try:
            ok, encoded = cv2.imencode(path.suffix, image)
        except cv2.error as err:
            raise DatasetWriteError(
                f"{shown_name(path)}: OpenCV could not encode the image "
                f"({getattr(err, 'err', None) or err}); give a uint8 grey or BGR image and a "
                ".png or .jpg name"
            ) from err
        if not ok:
            raise DatasetWriteError(
                f"{shown_name(path)}: OpenCV could not encode the image; give a uint8 grey or "
                "BGR image and a .png or .jpg name"
            )
        try:
            path.write_bytes(encoded.tobytes())
        except OSError as err:
            raise DatasetWriteError(f"{shown_name(path)}: cannot write ({err}); {_REMEDY}") from err
        return path

    def figure(
        self, name: str, fig: Any, *, dpi: int = 110, bbox_inches: str | None = None
    ) -> Path:
        """Lay out a matplotlib figure, save it and close it (also when saving fails).

        Args:
            name: the file (the format from its suffix).
            fig: a :class:`matplotlib.figure.Figure`.
            dpi: resolution.
            bbox_inches: ``"tight"`` to crop the saved figure to what is drawn.

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        import matplotlib.pyplot as plt  # only for figures: reading images needs no matplotlib

        path = self.path / name
        try:
            _make_folder(path.parent)
            fig.tight_layout()
            fig.savefig(path, dpi=dpi, bbox_inches=bbox_inches)
        except OSError as err:
            if isinstance(err, DatasetWriteError):
                raise
            raise DatasetWriteError(f"{path}: cannot write the figure ({err}); {_REMEDY}") from err
        finally:
            plt.close(fig)
        return path

    def _target(self, name: str) -> Path:
        path = self.path / name
        _make_folder(path.parent)
        return path


def _make_folder(path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise DatasetWriteError(f"{path}: is a file, not a folder; give a folder to write into")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DatasetWriteError(f"{path}: cannot create the folder ({err}); {_REMEDY}") from err


# --- run folders, whole or not at all ---------------------------------------------------------


class NewRunFolder:
    """A run folder written beside its target and moved into place when it is complete.

    Constructing it checks the target (nothing is written); entering creates the partial
    folder ``NAME.partial-PID`` with its :data:`MARKER` and gives a :class:`RunFolder` in it;
    leaving without an error renames it to ``NAME``, replacing an earlier run of the same
    command there; leaving with an error removes it, and the target is as it was. (An earlier
    run is renamed ``NAME.replaced-PID`` before the new one takes its name, then deleted: a
    process killed between the two renames leaves both, each whole and named as what it is.)

    Args:
        path: the target folder (its parents are created).
        command: what writes it, as the user types it (``"eval positioning"``): a run folder
            replaces only a run of the same command.
        inputs: files and folders the run reads, which must not be inside the target (the
            run would delete them).

    Raises:
        DatasetWriteError: the target is a file, a folder mailbot did not write (no marker;
            an empty folder is taken), a run of another command, or holds an input.
    """

    def __init__(self, path: Path, command: str, inputs: Iterable[Path] = ()) -> None:
        self.target = Path(path)
        self.command = command
        self.inputs = tuple(Path(p) for p in inputs)
        real = Path(os.path.realpath(self.target))  # a link to a folder: the folder it names
        self._real = real
        self.partial = real.with_name(f"{real.name}.partial-{os.getpid()}")
        self._replaces = self._check()

    def final(self, path: Path) -> Path:
        """Where a file written in the partial folder is once the run is in place."""
        return self.target / Path(path).relative_to(self.partial)

    def check(self) -> None:
        """Check now that the run can be written (the target as on construction, and the
        partial folder can be created), as a command does before its work.

        Raises:
            DatasetWriteError: naming the folder and what to do.
        """
        self._replaces = self._check()
        self._create()
        shutil.rmtree(self.partial, ignore_errors=True)

    def __enter__(self) -> RunFolder:
        self._replaces = self._check()
        self._create()
        return RunFolder(self.partial)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is not None:
            shutil.rmtree(self.partial, ignore_errors=True)
            return
        try:
            self._replaces = self._check()  # again: the target may have changed meanwhile
            self._move_into_place()
        except DatasetWriteError as err:
            raise DatasetWriteError(f"{err}; the finished run is in {self.partial}") from err

    def _check(self) -> str:
        """What is at the target: "nothing", "empty" (a folder) or "run" (an earlier run of
        this command); anything else raises."""
        where = self.target
        for item in self.inputs:
            real = Path(os.path.realpath(item))
            if real.exists() and (real == self._real or self._real in real.parents):
                raise DatasetWriteError(
                    f"{where}: holds {item}, which this run reads; the run replaces the folder, "
                    "so give an output folder outside what it reads"
                )
        if not self._real.exists():
            return "nothing"
        if not self._real.is_dir():
            raise DatasetWriteError(
                f"{where}: is a file, not a folder; give a folder to write the run into"
            )
        marker = self._real / MARKER
        if not marker.is_file():
            if not any(self._real.iterdir()):
                return "empty"
            raise DatasetWriteError(
                f"{where}: a folder that mailbot did not write (it has no {MARKER}); a run "
                "replaces its folder, so give a new folder, or empty this one yourself"
            )
        try:
            wrote = json.loads(marker.read_text(encoding="utf-8")).get("command")
        except (OSError, ValueError, AttributeError):
            wrote = None
        if wrote != self.command:
            what = f"a `{wrote}` run" if isinstance(wrote, str) else "a run"
            raise DatasetWriteError(
                f"{where}: holds {what} of mailbot, which this `{self.command}` run would "
                "replace; give another folder, or delete that one first"
            )
        return "run"

    def _create(self) -> None:
        if self.partial.exists():  # a process of the same pid before, killed: its leftovers
            shutil.rmtree(self.partial, ignore_errors=True)
        blocker = _file_above(self.partial)
        if blocker is not None:
            raise DatasetWriteError(
                f"{self.target}: cannot create the folder: {blocker} is a file, not a folder; "
                "give a folder to write the run into"
            )
        try:
            self.partial.parent.mkdir(parents=True, exist_ok=True)
            self.partial.mkdir()
            stamp = {"command": self.command, "pid": os.getpid()}
            (self.partial / MARKER).write_text(json.dumps(stamp) + "\n", encoding="utf-8")
        except OSError as err:
            shutil.rmtree(self.partial, ignore_errors=True)
            raise DatasetWriteError(
                f"{self.target}: cannot create the folder ({err.strerror or err}); {_REMEDY}"
            ) from err

    def _move_into_place(self) -> None:
        real, old = self._real, None
        try:
            if self._replaces == "empty":
                real.rmdir()
            elif self._replaces == "run":
                old = real.with_name(f"{real.name}.replaced-{os.getpid()}")
                real.rename(old)
            self.partial.rename(real)
        except OSError as err:
            if old is not None and not real.exists():
                old.rename(real)  # the earlier run back where it was
            raise DatasetWriteError(
                f"{self.target}: cannot move the finished run into place "
                f"({err.strerror or err}); {_REMEDY}"
            ) from err
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
            if old.exists():
                log.warning("%s: could not delete the replaced run; delete it yourself", old)


def staged(folder: Path, name: str) -> Path:
    """Where the file ``name`` of the run folder ``folder`` is written while the run goes on
    (a recording): beside the folder, on its file system, so that :meth:`RunFolder.move` takes
    it in by a rename; a run killed before its folder was written leaves it there, named after
    its run (``FOLDER.NAME``). The folder's parent is created.

    Raises:
        DatasetWriteError: the parent cannot be created.
    """
    real = Path(os.path.realpath(folder))
    _make_folder(real.parent)
    return real.with_name(f"{real.name}.{name}")


def _file_above(path: Path) -> Path | None:
    """The nearest existing folder above ``path``, when it is not a folder (a file in the way
    of creating ``path``), else None."""
    for parent in Path(path).parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def check_run_folder(path: Path, command: str, inputs: Iterable[Path] = ()) -> None:
    """Check, before a command's work, that its run folder can be written there.

    Raises:
        DatasetWriteError: see :class:`NewRunFolder` and :meth:`NewRunFolder.check`.
    """
    NewRunFolder(path, command, inputs).check()


# --- single output files ---------------------------------------------------------------------


def check_out_file(path: Path, flag: str) -> None:
    """Check, before a command's work, that the file ``path`` can be written: not a folder,
    in a folder that exists and takes new files.

    Args:
        path: the file to write.
        flag: the command-line flag that named it, for the message (``"--model"``).

    Raises:
        DatasetWriteError: naming the flag, the path and what to do.
    """
    path = Path(path)
    if path.is_dir():
        raise DatasetWriteError(f"{flag} {path}: is a folder; give the name of a file")
    if path.exists() and not path.is_file() and os.access(path, os.W_OK):
        return  # a device or a pipe (/dev/null): written through (new_file)
    blocker = _file_above(path)
    if blocker is not None:
        raise DatasetWriteError(
            f"{flag} {path}: {blocker} is a file, not a folder; give a file in a folder"
        )
    if not path.parent.is_dir():
        raise DatasetWriteError(
            f"{flag} {path}: the folder {path.parent} does not exist; create it first, or give "
            "a file in a folder that exists"
        )
    try:
        with tempfile.TemporaryFile(dir=path.parent):
            pass
    except OSError as err:
        raise DatasetWriteError(
            f"{flag} {path}: cannot write in {path.parent} ({err.strerror or err}); {_REMEDY}"
        ) from err


@contextlib.contextmanager
def new_file(path: Path) -> Iterator[Path]:
    """A file written whole or not at all: the block writes the path it is given (beside
    ``path``, with the same suffix), which replaces ``path`` when the block ends without an
    error and is deleted when it raises.

    A ``path`` that is not a regular file (``/dev/null``, ``/dev/stdout``, a named pipe) is
    written through once the block has ended, never replaced: a rename would put a plain file
    in the device's place (as root, for every program on the machine).

    Raises:
        DatasetWriteError: the file cannot be moved into place (or written through).
    """
    path = Path(path)
    special = path.exists() and not path.is_file()
    where = Path(tempfile.mkdtemp(prefix="mailbot-")) if special else path.parent
    partial = where / f".{path.stem}.partial-{os.getpid()}{path.suffix}"
    try:
        yield partial
        try:
            if special:
                with Path(path).open("wb") as out:
                    out.write(partial.read_bytes())
            else:
                partial.replace(path)
        except OSError as err:
            raise DatasetWriteError(
                f"{path}: cannot write it ({err.strerror or err}); {_REMEDY}"
            ) from err
    finally:
        partial.unlink(missing_ok=True)
        if special:
            with contextlib.suppress(OSError):
                where.rmdir()
