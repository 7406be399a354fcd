"""Figures a person reads at 800 px wide: no text smaller than 9 px and no two texts on top
of each other, measured on the drawn figure (compare-ql's Fig. 2, sensitivity's switching
points)."""

import itertools
import json

import pytest
from helpers import BUNDLED

from rtplan import load_model

WIDTH_PX, SMALLEST_PX = 800, 9.0


def texts_of(fig, dpi: float) -> list:
    """The figure drawn at ``dpi``: every visible, non-empty text with its box in pixels and
    its size in pixels."""
    from matplotlib.text import Text
    fig.set_dpi(dpi)
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    out = []
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text().strip() and t.get_figure() is not None:
            out.append((t.get_text(), t.get_window_extent(renderer),
                        t.get_fontsize() * dpi / 72.0))
    return out


def assert_readable(fig) -> None:
    width_in = fig.get_size_inches()[0]
    dpi = WIDTH_PX / width_in                      # as shown 800 px wide
    texts = texts_of(fig, dpi)
    assert texts
    for text, _, size in texts:
        assert size >= SMALLEST_PX, (text, size)
    for (a, box_a, _), (b, box_b, _) in itertools.combinations(texts, 2):
        overlap_x = min(box_a.x1, box_b.x1) - max(box_a.x0, box_b.x0)
        overlap_y = min(box_a.y1, box_b.y1) - max(box_a.y0, box_b.y0)
        assert overlap_x <= 0.5 or overlap_y <= 0.5, (a, b)


def test_the_compare_ql_strategy_figure_reads_at_800_px():
    from rtplan.paper.figures import DPI, WIDTH_IN, policy_chart
    from rtplan.pwd.exact import solve_exact
    model = load_model(BUNDLED)
    optimum = solve_exact(model).first_round()
    learned = dict(optimum, **{"IR-Pos-No": "moderate", "RR-Neu-Yes": "explain"})
    columns = [("exact optimum", optimum)] + [
        (f"{v}\npi*' of seed 12\n(found by 10 of 32 seeds)", learned)
        for v in ("revised", "standard", "counter-aware")]
    fig = policy_chart(model, columns, "a title\nof two lines")
    assert WIDTH_IN * DPI == WIDTH_PX
    assert_readable(fig)


def test_the_switching_figure_reads_at_800_px(tmp_path):
    from rtplan.cli.main import main
    from rtplan.output.figures import pyplot
    from rtplan.sensitivity.render import SWITCH_DPI, SWITCH_WIDTH_IN, switching_chart
    assert main(["sensitivity", "--samples", "0", "--out", str(tmp_path / "s"), "--quiet",
                 "--json"]) == 0
    switching = json.loads((tmp_path / "s" / "report.json").read_text())["switching"]
    assert len(switching["knobs"]) >= 30             # every knob of the bundled model
    assert SWITCH_WIDTH_IN * SWITCH_DPI == WIDTH_PX
    assert_readable(switching_chart(pyplot(), switching))


def test_the_check_catches_what_it_should():
    from rtplan.output.figures import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 2))
    ax.text(0.5, 0.5, "one", fontsize=10)
    ax.text(0.5, 0.5, "two", fontsize=10)
    with pytest.raises(AssertionError):
        assert_readable(fig)
    fig, ax = plt.subplots(figsize=(8, 2))
    ax.text(0.5, 0.5, "tiny", fontsize=5)
    with pytest.raises(AssertionError):
        assert_readable(fig)
