"""``mailbot read IMAGE``: find the doorplate in a photograph, read it, say whose office it is."""

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from navigation.cli._common import emit

if TYPE_CHECKING:
    from navigation.perception.plates import Reading

__all__ = ["add_parsers"]


def _read(args: argparse.Namespace) -> int:
    from navigation.io import read_image
    from navigation.perception.plates import PlateReader, directory_from_world
    from navigation.world import default_world, load_world
    from texture.imagefile import shown_name
    from vision.errors import ImageError

    world = load_world(args.directory) if args.directory else default_world()
    image = read_image(args.image, limit=args.config_data.io.image_limit())
    name = shown_name(args.image)
    with PlateReader(directory_from_world(world), args.engine) as reader:
        try:
            reading = reader.read(image)
        except ImageError as err:  # an image too small to hold a plate, say
            raise ImageError(f"{name}: {err}") from err
    emit(
        {"image": name, **reading.to_dict()},
        json=args.json,
        line=lambda: _text(name, reading),
    )
    return 0


def _text(image: str, reading: "Reading") -> str:
    """What ``read`` prints: no plate, a plate spoilt by glare, or the text and its match."""
    if not reading.found:
        return f"{image}: no plate found ({reading.reason})"
    corners = " ".join(f"({x:.1f}, {y:.1f})" for x, y in reading.corners_px)
    if reading.glare:
        return f"{image}: a plate at {corners}, spoilt by glare: {reading.advice}"
    m = reading.match
    verdict = {
        "match": f"{m.person.name}, room {m.room} (score {m.score:.2f})" if m.person else "",
        "ambiguous": "ambiguous: "
        + ", ".join(f"{c.occupant.name} ({c.score:.2f})" for c in m.candidates[:3]),
        "unknown": f"not in the directory (best score {m.score:.2f})",
    }[str(m.kind)]
    return (
        f"text:    {reading.text}\n"
        f"match:   {verdict}\n"
        f"corners: {corners}\n"
        f"engine:  {reading.engine}, {1000 * reading.elapsed_s:.0f} ms"
    )


def add_parsers(groups: argparse._SubParsersAction) -> None:
    rd = groups.add_parser(
        "read",
        help="find, read and match the doorplate in an image",
        description="Find the doorplate in an image (Harris corners, rectangle hypotheses), "
        "rectify it, read it (Tesseract, or the thesis's template matching) and match the "
        "text against the directory of occupants; print the text, the match, its score and "
        "the plate's corners. No plate, or a plate spoilt by glare, is a result, not an error.",
    )
    rd.add_argument("image", type=Path, help="photograph (PNG, JPEG, ...)")
    rd.add_argument(
        "--directory",
        type=Path,
        metavar="MAP",
        help="map file with the occupants (default: the thesis corridor)",
    )
    rd.add_argument(
        "--engine",
        choices=("tesseract", "template"),
        default="tesseract",
        help="OCR engine (default tesseract)",
    )
    rd.add_argument("--json", action="store_true", help="print JSON on stdout")
    rd.set_defaults(handler=_read)
