"""Every PNG of a report says "simulated" in its title when the sessions are simulated (the title
is drawn and also kept as the PNG's Title text, which these tests read)."""

from __future__ import annotations

import pytest
from PIL import Image
from reports_data import build_fake_catalog

from reports.report import FIGURES_DIR, write_report


def figure_titles(tmp_path, simulated: bool) -> dict[str, str]:
    catalog = build_fake_catalog(tmp_path, simulated=simulated, anticipation=True)
    report = write_report(catalog, tmp_path / "reports", tmp_path)
    pngs = sorted((report.parent / FIGURES_DIR).glob("*.png"))
    assert {p.name.split("_")[0] for p in pngs} == {"confusion", "timeline", "anticipation"}
    titles = {}
    for png in pngs:
        with Image.open(png) as image:
            titles[png.name] = image.text["Title"]
    return titles


@pytest.mark.parametrize("simulated", [True, False])
def test_each_figure_title_says_simulated_when_the_data_is(tmp_path, simulated) -> None:
    titles = figure_titles(tmp_path, simulated)
    if simulated:
        assert all(title.endswith("\nsimulated data") for title in titles.values()), titles
    else:
        assert not any("simulated" in title for title in titles.values()), titles
    assert titles["confusion_affordance.png"].startswith("affordance: full model, ground-truth segmentation")
