"""Tests of texture.report and texture._markdown: table text, UTF-8 files, failed writes.

The report's numbers are tested in test_analysis.py and end to end in test_cli.py; here only how
it is written: the markdown helpers' exact text, and files and errors of ``write_report``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from texture import plots
from texture._markdown import section, table
from texture.analysis import AnalysisSettings, analyse
from texture.dataset import TextureParams, build_dataset
from texture.errors import OutputError, ParameterError
from texture.report import write_report
from texture.selection import Ranked

# --- table and section -------------------------------------------------------------------------


def test_table_writes_header_rule_and_rows():
    lines = table(["rank", "feature", "BD"], [[1, "con_0", "4.490"], [2, "asm_0", "0.5"]], "rlr")
    assert lines == [
        "| rank | feature | BD |",
        "|---:|---|---:|",
        "| 1 | con_0 | 4.490 |",
        "| 2 | asm_0 | 0.5 |",
    ]


def test_table_without_rows_is_header_and_rule():
    assert table(["a"], [], "l") == ["| a |", "|---|"]


@pytest.mark.parametrize("align", ["rl", "rlrr"])
def test_table_rejects_an_align_of_another_length(align):
    with pytest.raises(ParameterError, match=rf"align '{align}' .* 3 columns"):
        table(["a", "b", "c"], [], align)


def test_table_rejects_an_align_letter_other_than_l_and_r():
    with pytest.raises(ParameterError, match=r"align 'lcr' must give l or r"):
        table(["a", "b", "c"], [], "lcr")


def test_table_rejects_a_row_of_another_length():
    with pytest.raises(ParameterError, match=r"row \[1\] has 1 cells; the table has 2 columns"):
        table(["a", "b"], [[1, 2], [1]], "ll")


def test_section_puts_a_blank_line_before_the_heading_and_each_block():
    assert section("Title", ["para"], ["| a |", "|---|"]) == [
        "",
        "## Title",
        "",
        "para",
        "",
        "| a |",
        "|---|",
    ]
    assert section("Figures", []) == ["", "## Figures", ""]


# --- write_report ------------------------------------------------------------------------------

PARAMS = TextureParams(block_px=16, features=("asm_0", "con_0", "cor_0", "ent_0"))
SETTINGS = AnalysisSettings(top_1d=2, top_2d=2, sfs_max=2, select_features=1, folds=2)


@pytest.fixture(scope="module")
def photographs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two 64 x 48 px images a class, noise and a smooth ramp, with non-ASCII file names."""
    root = tmp_path_factory.mktemp("photos")
    rng = np.random.default_rng(5)
    folders = {"rough": root / "rough", "smooth": root / "smooth"}
    for folder in folders.values():
        folder.mkdir()
    ramp = np.tile(np.linspace(0, 255, 64), (48, 1))
    for i in range(2):
        rough = rng.integers(0, 256, (48, 64), dtype=np.uint8)
        smooth = np.clip(ramp + rng.normal(0, 4, ramp.shape), 0, 255).astype(np.uint8)
        assert cv2.imwrite(str(folders["rough"] / f"rauh_größe_{i}.png"), rough)
        assert cv2.imwrite(str(folders["smooth"] / f"glatt_{i}.png"), smooth)
    return folders


@pytest.fixture(scope="module")
def analysed(photographs):
    data = build_dataset(photographs, PARAMS)
    return data, analyse(data, SETTINGS)


def test_write_report_writes_utf8_text_and_csv(tmp_path, analysed):
    data, analysis = analysed
    written = write_report(data, analysis, tmp_path / "rep")
    assert [p.name for p in written[:2]] == ["report.md", "report.json"]
    assert all(p.is_file() for p in written)
    with (tmp_path / "rep" / "samples.csv").open(encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["class", "image", "x", "y"]
    assert "rauh_größe_0.png" in {row[1] for row in rows[1:]}
    # csv rows end in \r\n and nothing doubles them (the file was opened with newline="")
    raw = (tmp_path / "rep" / "samples.csv").read_bytes()
    assert raw.count(b"\r\n") == len(rows) and b"\r\r\n" not in raw
    assert "größe".encode() in raw
    md = (tmp_path / "rep" / "report.md").read_bytes().decode("utf-8")
    assert md.startswith("# Texture classification report\n")


def test_write_report_raises_output_error_naming_a_file_it_cannot_write(tmp_path, analysed):
    data, analysis = analysed
    out = tmp_path / "rep"
    (out / "report.md").mkdir(parents=True)  # a folder where the file should go
    with pytest.raises(OutputError, match=r"report\.md: cannot write it") as info:
        write_report(data, analysis, out)
    assert isinstance(info.value, OSError)


def test_write_report_raises_output_error_for_a_csv_it_cannot_write(tmp_path, analysed):
    data, analysis = analysed
    out = tmp_path / "rep"
    (out / "loo.csv").mkdir(parents=True)
    with pytest.raises(OutputError, match=r"loo\.csv: cannot write it"):
        write_report(data, analysis, out)


RANKED = [Ranked((0,), 2.0, False), Ranked((1,), 1.0, False)]


def test_a_figure_in_a_missing_folder_raises_output_error_naming_it(tmp_path):
    path = tmp_path / "missing" / "bd_1d.png"
    with pytest.raises(OutputError, match=r"bd_1d\.png: cannot write the figure"):
        plots.plot_bd_1d(RANKED, ["a", "b"], path)


def test_a_figure_with_a_suffix_matplotlib_cannot_write_raises_output_error(tmp_path):
    with pytest.raises(OutputError, match=r"bd_1d\.xyz: cannot write the figure .* \.png"):
        plots.plot_bd_1d(RANKED, ["a", "b"], tmp_path / "bd_1d.xyz")
