"""report.html renders in headless Chromium: every image loads, the video has a source, and the
console stays silent; for a run, an analysis and a reproduction directory."""

import shutil
from pathlib import Path

import pytest

from sagabot.cli import main
from sagabot.evolution.report import write_report
from tests.test_transfer import EVOLVED

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
TINY = ["--set", "saga.population=4", "--set", "trials.trials=2", "--set", "trials.steps=8"]


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium (Debian's chromium and chromium-driver, which make setup installs)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not shutil.which(str(p))]
    assert not missing, f"{missing} missing: make setup installs chromium and chromium-driver"
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


def rendered(browser, page: Path) -> dict[str, object]:
    browser.get(page.resolve().as_uri())
    return {
        "images": browser.execute_script(
            "return [...document.images].map(i => [i.complete, i.naturalWidth])"
        ),
        "videos": browser.execute_script(
            "return [...document.querySelectorAll('video')].map(v => v.currentSrc)"
        ),
        "svgs": browser.execute_script("return document.querySelectorAll('svg').length"),
        "headings": browser.execute_script(
            "return [...document.querySelectorAll('h2')].map(h => h.textContent)"
        ),
        "errors": [e for e in browser.get_log("browser") if e["level"] == "SEVERE"],
    }


def assert_renders(page: dict[str, object]) -> None:
    assert page["images"] and all(done and width > 0 for done, width in page["images"]), page
    assert page["errors"] == []


def test_an_analysis_report_renders_every_figure_and_the_video(browser, tmp_path):
    out = tmp_path / "analysis"
    assert main(["analyse", str(EVOLVED), "--out", str(out), "--trials", "2"]) == 0
    page = rendered(browser, out / "report.html")
    assert_renders(page)
    assert len(page["images"]) == 9  # the network twice, trajectories, activity, heights, rφ
    assert len(page["videos"]) == 1 and page["videos"][0].startswith("data:video/webm;base64,")
    assert "Analysis" in page["headings"]


def test_a_run_report_shows_the_configuration_the_curves_and_the_best_network(browser, tmp_path):
    run = tmp_path / "run"
    assert main(["evolve", "--out", str(run), "--generations", "2", "--workers", "1", *TINY]) == 0
    assert main(["replay", str(run), "--trials", "1"]) == 0
    assert main(["report", str(run)]) == 0
    page = rendered(browser, run / "report.html")
    assert_renders(page)
    assert page["svgs"] == 1 and len(page["videos"]) == 1
    assert page["headings"][:3] == ["Configuration", "Evolution", "The best controller"]


def test_a_reproduction_report_has_its_table(browser, tmp_path):
    argv = ["reproduce", "--out", str(tmp_path), "--populations", "1", "--generations", "1"]
    assert main([*argv, *TINY, "--trials", "2", "--workers", "1"]) == 0
    page = rendered(browser, tmp_path / "report.html")
    assert page["errors"] == [] and "Reproduction" in page["headings"]
    text = browser.execute_script("return document.body.innerText")
    assert "fixed/p0" in text and "varying/p0" in text


def test_a_directory_with_nothing_to_report_is_refused(tmp_path):
    with pytest.raises(ValueError, match="holds no run, analysis or reproduction"):
        write_report(tmp_path)


@pytest.mark.parametrize(
    ("name", "text", "problem"),
    [
        ("analysis.json", "{not json", "Expecting property name"),
        ("analysis.json", '{"trials": 8}', "missing key 'original'"),
        ("results.json", '{"runs": {}}', "missing key 'summary'"),
    ],
)
def test_a_malformed_file_is_named_not_a_traceback(tmp_path, name, text, problem):
    (tmp_path / name).write_text(text)
    with pytest.raises(ValueError, match=f"{name}: not as sagabot writes it") as error:
        write_report(tmp_path)
    assert problem in str(error.value)
    assert not (tmp_path / "report.html").exists()
