"""The README's "From Python" section, run: its code cannot go stale.

Each ```python block of the section runs in a fresh folder holding the sample data, as a reader
would run it: a block of ``>>>`` lines as a doctest (its printed outputs checked), any other as
a script, whose results are then checked against :func:`tcpe_cli.analyse` on the same file. A
block that imports kineticstoolkit is skipped where it is not installed (it is not in the test
extra); pyomeca is in the extra, so its block always runs.
"""

import doctest
import importlib.util
import re

import numpy as np
import pytest
from _shared import ROOT, SAMPLE_DATA, SAMPLE_TRIAL

import tcpe_cli

SECTION = "From Python"


def section_blocks(text: str, title: str) -> list[tuple[int, str]]:
    """The ```python blocks of the README section ``## title``, up to the next ``## ``: each
    with the README's 0-based line number of its first line."""
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    assert match, f"README.md has no section '## {title}'"
    return [
        (text.count("\n", 0, match.start(1) + block.start(1)), block.group(1))
        for block in re.finditer(r"^```python\n(.*?)^```", match.group(1), re.MULTILINE | re.DOTALL)
    ]


BLOCKS = section_blocks((ROOT / "README.md").read_text(encoding="utf-8"), SECTION)


def imported(code: str) -> set[str]:
    return set(re.findall(r"^(?:import|from) (\w+)", code, re.MULTILINE))


@pytest.fixture
def in_sample_folder(tmp_path, monkeypatch):
    (tmp_path / "sample_data").symlink_to(SAMPLE_DATA, target_is_directory=True)
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def analysed():
    """What the snippets must agree with: the file analysed by tcpe_cli.analyse."""
    return tcpe_cli.analyse(SAMPLE_TRIAL, cluster="markers5-11")


def test_the_section_has_its_examples():
    kinds = [(">>>" in b, imported(b)) for _, b in BLOCKS]
    assert kinds[0][0], "the worked example first, as a doctest"
    assert any("kineticstoolkit" in names for _, names in kinds)
    assert any("pyomeca" in names for _, names in kinds)


@pytest.mark.parametrize(
    "line, code",
    [
        # the pyomeca block imports xarray and pyomeca (some seconds): slow
        pytest.param(line, code, marks=pytest.mark.slow)
        if "pyomeca" in imported(code)
        else (line, code)
        for line, code in BLOCKS
    ],
    ids=[f"line{line + 1}" for line, _ in BLOCKS],
)
def test_readme_block_runs(line, code, in_sample_folder, analysed):
    # pyomeca is in the test extra (a missing one fails here); kineticstoolkit is not (about
    # 250 MB): its block runs where it is installed
    if "kineticstoolkit" in imported(code) and importlib.util.find_spec("kineticstoolkit") is None:
        pytest.skip("kineticstoolkit is not installed")
    if ">>>" in code:
        test = doctest.DocTestParser().get_doctest(code, {}, "README", "README.md", line)
        runner = doctest.DocTestRunner(
            verbose=False, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
        )
        runner.run(test, out=lambda report: pytest.fail(report, pytrace=False))
        assert runner.summarize(verbose=False).attempted == len(test.examples) > 0
        return
    namespace: dict = {"__name__": "__main__"}
    exec(compile("\n" * line + code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
    expected = analysed.frames
    table = namespace["table"]
    assert len(table) == len(expected)
    for column in ("phi_true", "phi_combined", "phi_E", "phi_HD", "phi_RB"):
        # the pyomeca block takes its axis from frame 0, the pipeline from every frame
        tolerance = 1e-6 if "kineticstoolkit" in imported(code) else 0.1
        np.testing.assert_allclose(table[column], expected[column], atol=tolerance, err_msg=column)


def test_the_plain_numpy_path_of_the_pyomeca_block(analysed):
    """The pyomeca block's arrays, built from read_trial's points without pyomeca: its shapes,
    order and units, so that the path is tested where pyomeca is not installed."""
    import pandas as pd

    from tcpe_cli.engine import analyse_cluster

    trial = tcpe_cli.read_trial(SAMPLE_TRIAL)
    xyz = trial.points  # (frames, markers, 3), mm, as the block's xyz
    soft, rod = xyz[:, 4:11], xyz[:, :4]
    res = analyse_cluster(
        soft, soft[0], xyz[0, 1] - xyz[0, 0], true_points=rod, true_reference=rod[0]
    )
    table = pd.DataFrame({f"phi_{m}": a for m, a in res.angles.items()}, index=trial.times)
    for column in ("phi_true", "phi_combined", "phi_HD"):
        np.testing.assert_allclose(table[column], analysed.frames[column], atol=0.1)
    axis = analysed.trial_result.selection.axis  # the pipeline's axis: then exactly the same
    same = analyse_cluster(soft, soft[0], axis, true_points=rod, true_reference=rod[0])
    for m in ("true", "combined", "HD"):
        np.testing.assert_allclose(same.angles[m], analysed.frames[f"phi_{m}"], atol=1e-9)
