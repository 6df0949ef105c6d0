"""The web console in headless Debian Chromium: live loop, joystick, decoding, the env's cursor
filter, errors, parity.

Needs /usr/bin/chromium and /usr/bin/chromedriver (`apt-get install chromium chromium-driver`):
without them a local run skips, saying so, and a CI run (`CI=true`) fails. onnxruntime-web is
the package's vendored copy (no npm). The toy ONNX pair below follows the console's contract
and exists only to test the plumbing; the shipped exports are compared with the Python
streaming encoder, and the console of the installed wheel runs its live loop.
"""

import json
import math
import os
import re
import shutil
import statistics
import threading
import time
import warnings
from contextlib import contextmanager
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch

from jenkins_env.console.server import ORT_DIR, STATIC_DIR, ConsoleServer, cursor_filters
from jenkins_env.filters import CursorFilter, CursorFilterConfig
from jenkins_env.resources import model_path

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--window-size=1400,1000",
)
SHIPPED = model_path("onnx")
# Where to also save the shipped-models screenshot (the README's docs/console.png).
SCREENSHOT_COPY = os.environ.get("JENKINS_CONSOLE_SCREENSHOT")

BINS_PER_S = 50.0
"""The page's clock: one 20 ms bin at a time."""
MAX_CATCH_UP_BINS = int(
    re.search(r"MAX_CATCH_UP_BINS = (\d+)", (STATIC_DIR / "app.js").read_text()).group(1)
)
"""app.js's: after a stall the clock runs up to this many bins early to catch up, no more."""
PAGE_CEILING_S = 120
"""Longest wait for the page (a script, an element); only a hang reaches it on a busy machine."""
HISTORY_BINS = int(re.search(r"HISTORY_BINS = (\d+)", (STATIC_DIR / "app.js").read_text()).group(1))
"""app.js's: how many bins ``window.jenkins.history`` keeps."""

pytestmark = pytest.mark.browser

TOY_UNITS = 16


class ToyEncoder(torch.nn.Module):
    """Cosine-tuned Poisson-like logits; the state is a leaky trace of past counts."""

    def __init__(self, n_units: int):
        super().__init__()
        angle = torch.arange(n_units) * 2 * math.pi / n_units
        self.register_buffer("pref", torch.stack([torch.cos(angle), torch.sin(angle)], 1))
        self.register_buffer("k", torch.arange(9, dtype=torch.float32))
        self.register_buffer(
            "log_k_factorial", torch.tensor([math.lgamma(k + 1) for k in range(9)])
        )

    def forward(self, counts, lookahead, state):
        velocity = lookahead.mean(1)
        log_rate = -0.7 + 1.5 * (velocity @ self.pref.T) / 0.6 - 0.2 * state
        logits = log_rate[..., None] * self.k - self.log_k_factorial
        return logits, 0.8 * state + 0.2 * counts


class ToyDecoder(torch.nn.Module):
    """Population vector of the window's mean counts."""

    def __init__(self, encoder: ToyEncoder):
        super().__init__()
        self.register_buffer("pref", encoder.pref.clone())

    def forward(self, window):
        return window.mean(1) @ self.pref * 0.1


def export_toy_decoder(folder: Path, n_units: int) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            ToyDecoder(ToyEncoder(n_units)).eval(),
            (torch.zeros(1, 50, n_units),),
            folder / "decoder.onnx",
            input_names=["window"],
            output_names=["velocity"],
            dynamo=False,
        )
    (folder / "decoder.json").write_text(
        json.dumps({"n_units": n_units, "window_bins": 50, "bin_s": 0.02})
    )


def export_encoder_step(module, folder: Path, n_units: int, state_shape, **extra) -> None:
    """`module(counts, lookahead, state)` as encoder.onnx / encoder.json at batch 1."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            (torch.zeros(1, n_units), torch.zeros(1, 40, 2), torch.zeros(*state_shape)),
            folder / "encoder.onnx",
            input_names=["counts", "lookahead", "state"],
            output_names=["logits", "next_state"],
            dynamo=False,
        )
    card = {"n_units": n_units, "lookahead_bins": 40, "bin_s": 0.02, "count_classes": 9}
    card.update(state_shape=list(state_shape), hand_to_robot=1.0, **extra)
    (folder / "encoder.json").write_text(json.dumps(card))


def export_toy_models(folder: Path) -> ToyEncoder:
    folder.mkdir(parents=True, exist_ok=True)
    encoder = ToyEncoder(TOY_UNITS).eval()
    export_encoder_step(encoder, folder, TOY_UNITS, (1, TOY_UNITS))
    export_toy_decoder(folder, TOY_UNITS)
    return encoder


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("toy_onnx")
    return folder, export_toy_models(folder)


@contextmanager
def serve(models_dir, ort_dir=ORT_DIR):
    srv = ConsoleServer(("127.0.0.1", 0), models_dir, ort_dir=ort_dir)
    thread = threading.Thread(target=srv.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    try:
        yield srv.url
    finally:
        srv.shutdown()
        srv.server_close()


@pytest.fixture(scope="module")
def browser(chromium, tmp_path_factory):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium_path, chromedriver_path = chromium
    options = webdriver.ChromeOptions()
    options.binary_location = str(chromium_path)
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    downloads = tmp_path_factory.mktemp("downloads")
    options.add_experimental_option("prefs", {"download.default_directory": str(downloads)})
    service = Service(executable_path=str(chromedriver_path))
    driver = webdriver.Chrome(service=service, options=options)
    driver.set_script_timeout(PAGE_CEILING_S)
    driver.downloads = downloads
    yield driver
    driver.quit()


def call(driver, expression):
    """Await a JS promise expression in the page; raise its error message if it rejects."""
    result = driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        f"Promise.resolve().then(() => {expression})"
        ".then((v) => done({ok: v}), (e) => done({err: String(e && e.message || e)}));"
    )
    if "err" in result:
        raise AssertionError(f"page error: {result['err']}")
    return result["ok"]


def open_console(driver, url, seed=1):
    """Load the page, wait until its models are loaded, and check that everything it fetched,
    onnxruntime-web included, came back 200."""
    driver.get(f"{url}?seed={seed}")
    info = call(driver, "window.jenkins.ready")
    loaded = driver.execute_script(
        "return performance.getEntriesByType('navigation').concat("
        "performance.getEntriesByType('resource')).map((e) => [e.name, e.responseStatus])"
    )
    failed = [(name, status) for name, status in loaded if status != 200]
    assert not failed, f"the page got non-200 replies: {failed}"
    fetched = {name.removeprefix(url.rstrip("/")).split("?")[0] for name, _ in loaded}
    ort = {"/ort/ort.wasm.min.mjs", "/ort/ort-wasm-simd-threaded.mjs"}
    assert ort | {"/static/app.js", "/ort/ort-wasm-simd-threaded.wasm"} <= fetched, fetched
    return info


def assert_paced(rate, seconds):
    """The 20 ms clock never runs ahead of real time by more than its catch-up after a stall
    (which a busy machine causes); slower happens only on a busy machine, so the lower bound is
    that the loop runs at all (speed is a benchmark figure, reported, not a test)."""
    fastest = BINS_PER_S + (MAX_CATCH_UP_BINS + 1) / seconds
    assert BINS_PER_S * 0.25 < rate < fastest, f"{rate:.1f} bins/s over {seconds} s"


def hold_joystick(driver, dx, dy, drag_ms=250):
    """Press the knob and drag it by (dx, dy) CSS pixels over ``drag_ms`` (0: at once); the
    caller releases it."""
    from selenium.webdriver import ActionChains
    from selenium.webdriver.common.by import By

    pad = driver.find_element(By.ID, "joystick")
    chain = ActionChains(driver, duration=drag_ms)
    chain.move_to_element(pad).click_and_hold().move_by_offset(dx, dy).perform()


def release_joystick(driver):
    from selenium.webdriver import ActionChains

    ActionChains(driver).release().perform()


def bins_per_second(driver, seconds):
    first = driver.execute_script("return window.jenkins.stats()")
    time.sleep(seconds)
    last = driver.execute_script("return window.jenkins.stats()")
    return (last["bins"] - first["bins"]) / ((last["now_ms"] - first["now_ms"]) / 1000.0)


def wait_until(driver, condition_js, what):
    """Wait (up to the page ceiling) until the JS expression ``condition_js`` is true."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, PAGE_CEILING_S, poll_frequency=0.05).until(
        lambda d: d.execute_script(f"return Boolean({condition_js})"),
        message=f"the page did not get to {what} within {PAGE_CEILING_S} s",
    )


def python_cursor(settings, velocities):
    """``velocities`` (T, 2) m/s clipped to the env's action bounds, through
    ``jenkins_env.filters.CursorFilter`` with the served ``settings``: positions (T, 2) m."""
    config = CursorFilterConfig(**{f.name: settings[f.name] for f in fields(CursorFilterConfig)})
    cursor = CursorFilter(config)
    limit = settings["action_limit"]
    return np.array([cursor.step(np.clip(v, -limit, limit)) for v in np.asarray(velocities)])


def mean_decoded(driver, n_bins):
    history = driver.execute_script(f"return window.jenkins.history({n_bins})")
    return np.mean([h["decoded"] for h in history], axis=0), np.mean(
        [h["joystick"] for h in history], axis=0
    )


def screenshot(driver, path):
    driver.save_screenshot(str(path))
    if SCREENSHOT_COPY:
        shutil.copyfile(path, SCREENSHOT_COPY)


def test_toy_models_live_loop_joystick_and_recording(browser, toy, tmp_path, capsys):
    folder, _ = toy
    with serve(folder) as url:
        info = open_console(browser, url)
        assert info["n_units"] == TOY_UNITS
        browser.find_element("id", "record").click()
        hold_joystick(browser, 80, 0)  # right: +x
        rate = bins_per_second(browser, 2.0)
        decoded, joystick = mean_decoded(browser, 50)
        release_joystick(browser)
        browser.find_element("id", "record").click()
        browser.save_screenshot(str(tmp_path / "console_toy.png"))
        report(capsys, f"live loop, toy models: {rate:.1f} bins/s")
        assert_paced(rate, 2.0)
        assert joystick[0] > 0.3 and abs(joystick[1]) < 0.05
        assert decoded[0] > 0 and decoded[0] > 3 * abs(decoded[1])
        assert browser.find_element("id", "error").is_displayed() is False

        recording = browser.execute_script("return window.jenkins.recording()")
        n = len(recording["t_s"])
        assert n > 60 and np.asarray(recording["spikes"]).shape == (n, TOY_UNITS)
        assert np.asarray(recording["joystick_velocity"])[:, 0].max() > 0.3
        browser.find_element("id", "download").click()
        deadline = time.monotonic() + PAGE_CEILING_S
        while time.monotonic() < deadline and not list(browser.downloads.glob("*.json")):
            time.sleep(0.2)
        from jenkins_env.console.recording import load_recording

        saved = load_recording(next(browser.downloads.glob("*.json")))
        assert saved["spikes"].shape[1] == TOY_UNITS and len(saved["t_s"]) == n
        assert saved["cursor_filter"] == {"name": "env", **cursor_filters()["env"]}

        from selenium.webdriver.support.ui import Select

        Select(browser.find_element("id", "filter")).select_by_value("paper")
        assert browser.execute_script("return window.jenkins.stats().filter") == "paper"
        assert browser.find_element("id", "filter-equation").text.startswith("p = 0.95 p + v")


def test_page_cursor_filters_are_the_envs(browser, toy):
    """filter.js with the settings /status.json serves steps exactly as jenkins_env.filters
    (velocities beyond the action bounds, positions pinned at the reach plane's edge)."""
    folder, _ = toy
    rng = np.random.default_rng(4)
    velocity = np.concatenate([rng.normal(0, 1.0, (200, 2)), np.full((60, 2), 0.6)])
    with serve(folder) as url:
        open_console(browser, url)
        for name, settings in cursor_filters().items():
            positions = call(
                browser,
                "Promise.all([import('/static/filter.js'), fetch('/status.json').then((r) => r.json())])"
                ".then(([m, status]) => {"
                f"  const f = new m.CursorFilter(status.cursor_filters.presets[{json.dumps(name)}]);"
                f"  return {json.dumps(velocity.tolist())}.map((v) => f.step(v));"
                "})",
            )
            expected = python_cursor(settings, velocity)
            assert np.abs(velocity).max() > settings["action_limit"]
            assert np.isclose(np.abs(expected), settings["limit_m"]).any(), name
            np.testing.assert_allclose(positions, expected, rtol=0, atol=1e-12, err_msg=name)


def test_toy_deterministic_probabilities_match_torch(browser, toy):
    folder, encoder = toy
    rng = np.random.default_rng(3)
    n_steps = 60
    velocity = np.cumsum(rng.normal(0, 0.05, (n_steps, 2)), axis=0).clip(-0.6, 0.6)
    uniforms = rng.random((n_steps, TOY_UNITS))
    with serve(folder) as url:
        open_console(browser, url)
        out = call(
            browser,
            "window.jenkins.runDeterministic("
            + json.dumps({"velocity": velocity.tolist(), "uniforms": uniforms.tolist()})
            + ")",
        )
    np.testing.assert_allclose(
        out["cursor"], python_cursor(cursor_filters()["env"], out["decoded"]), atol=1e-12
    )
    probs = np.asarray(out["probs"]).reshape(n_steps, TOY_UNITS, 9)
    counts = np.asarray(out["counts"])
    state = torch.zeros(1, TOY_UNITS)
    prev = torch.zeros(1, TOY_UNITS)
    for t in range(n_steps):
        ahead = torch.tensor(velocity[t], dtype=torch.float32).expand(1, 40, 2)
        logits, state = encoder(prev, ahead, state)
        expected = torch.softmax(logits.double(), -1)[0].numpy()
        np.testing.assert_allclose(probs[t], expected, atol=1e-4)
        cdf = np.cumsum(expected[:, :-1], axis=-1)
        np.testing.assert_array_equal(counts[t], (uniforms[t][:, None] >= cdf).sum(-1))
        prev = torch.tensor(counts[t : t + 1], dtype=torch.float32)


def test_malformed_or_missing_files_show_an_error(browser, toy, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions
    from selenium.webdriver.support.ui import WebDriverWait

    folder, _ = toy
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "encoder.onnx").write_bytes(b"this is not an onnx file")
    incomplete = tmp_path / "incomplete"
    shutil.copytree(folder, incomplete)
    (incomplete / "decoder.onnx").unlink()
    mismatched = tmp_path / "mismatched"
    shutil.copytree(folder, mismatched)
    card = json.loads((mismatched / "encoder.json").read_text())
    (mismatched / "encoder.json").write_text(json.dumps({**card, "state_shape": [1, 3]}))
    cases = (
        (broken, ORT_DIR, "", "encoder.onnx is not a usable ONNX model"),
        (incomplete, ORT_DIR, "", "lacks decoder.onnx"),
        (mismatched, ORT_DIR, "", "a step failed"),
        (folder, tmp_path / "no-ort", "", "pip install --force-reinstall"),
        (folder, ORT_DIR, "?filter=leaky", 'unknown cursor filter "leaky"; the server offers env'),
    )
    for models_dir, ort_dir, query, words in cases:
        with serve(models_dir, ort_dir) as url:
            browser.get(url + query)
            box = WebDriverWait(browser, PAGE_CEILING_S).until(
                expected_conditions.visibility_of_element_located((By.ID, "error"))
            )
            assert words in box.text and "cannot run" in box.text
    screenshot_path = tmp_path / "console_error.png"
    browser.save_screenshot(str(screenshot_path))


@pytest.fixture(scope="module")
def untrained_transformer(tmp_path_factory):
    """A paper-sized transformer (192 units) with random weights and its step graph.

    `EncoderStep` exported with the fast TorchScript exporter at batch 1; the shipped export
    (made by `jenkins export-onnx`) is compared separately below.
    """
    from jenkins_env.constants import N_UNITS_JENKINS
    from jenkins_env.encoders import TransformerEncoder
    from jenkins_env.encoders.model import SpikeTransformer, TransformerConfig
    from jenkins_env.onnx_export import EncoderStep, state_size

    torch.manual_seed(0)
    model = SpikeTransformer(TransformerConfig(n_units=N_UNITS_JENKINS)).eval()
    model.set_velocity_stats([0.0, 0.0], [0.2, 0.2])
    folder = tmp_path_factory.mktemp("transformer_onnx")
    shape = (1, state_size(model))
    export_encoder_step(
        EncoderStep(model), folder, N_UNITS_JENKINS, shape, context_bins=model.cfg.context
    )
    export_toy_decoder(folder, N_UNITS_JENKINS)
    return folder, TransformerEncoder(model, {"temperature": 1.0})


def compare_with_python_stream(browser, models_dir, encoder, n_steps, seed):
    """Step the Python encoder, replay its uniform draws and counts in the page, compare.

    Returns the page's median encoder step time (ms) over a further 200 steps, and the
    counts fed back and the page's decoded velocities of the compared run.
    """
    card = json.loads((models_dir / "encoder.json").read_text())
    n_units = card["n_units"]
    angle = np.linspace(0, 2 * np.pi, n_steps)
    velocity = 0.3 * np.stack([np.cos(angle), np.sin(angle)], 1)
    rng = np.random.default_rng(seed)
    encoder.reset(1)
    py_probs, py_counts = [], []
    for t in range(n_steps):
        ahead = np.repeat(velocity[t][None, None], card["lookahead_bins"], axis=1)
        py_counts.append(encoder.step(ahead, [rng])[0])
        py_probs.append(encoder.last_probs[0])
    uniforms = np.random.default_rng(seed).random((n_steps, n_units))  # the draws made above
    inputs = {
        "velocity": velocity.tolist(),
        "uniforms": uniforms.tolist(),
        "feedback": np.asarray(py_counts).tolist(),
        "temperature": encoder.temperature,
    }
    with serve(models_dir) as url:
        open_console(browser, url)
        out = call(browser, f"window.jenkins.runDeterministic({json.dumps(inputs)})")
        timing = call(
            browser,
            "window.jenkins.runDeterministic({velocity: Array(200).fill([0.2, -0.1])})"
            ".then((o) => o.encode_ms)",
        )
    probs = np.asarray(out["probs"]).reshape(n_steps, n_units, -1)
    np.testing.assert_allclose(probs, np.asarray(py_probs), atol=1e-4)
    agree = (np.asarray(out["counts"]) == np.asarray(py_counts)).mean()
    assert agree > 0.999, f"only {agree:.4%} of sampled counts equal Python's for the same draws"
    # the page decodes the counts it was fed back: Python's
    return statistics.median(timing[20:]), np.asarray(py_counts), np.asarray(out["decoded"])


def report(capsys, line):
    """Print past pytest's capture so CI logs show the figure."""
    with capsys.disabled():
        print(f"\n[console] {line}")


def test_exported_transformer_matches_python_streaming_encoder(
    browser, untrained_transformer, capsys
):
    folder, encoder = untrained_transformer
    context = json.loads((folder / "encoder.json").read_text())["context_bins"]
    step_ms, _, _ = compare_with_python_stream(browser, folder, encoder, context + 16, seed=11)
    report(
        capsys,
        f"in-browser encoder step (wasm, 1 thread), untrained paper-sized transformer: {step_ms:.2f} ms per 20 ms bin",
    )


@pytest.mark.skipif(not (SHIPPED / "encoder.onnx").is_file(), reason="no shipped ONNX export yet")
def test_shipped_export_matches_python_streaming_encoder(browser, capsys):
    from jenkins_env.decoders import load_decoder
    from jenkins_env.encoders import load_encoder

    encoder = load_encoder("transformer")
    step_ms, counts, decoded = compare_with_python_stream(browser, SHIPPED, encoder, 80, seed=12)
    expected = load_decoder("mlp").predict(counts, [0, len(counts)])  # zero-padded, as the page
    np.testing.assert_allclose(decoded, expected, atol=1e-4)
    report(capsys, f"in-browser encoder step (wasm, 1 thread), shipped: {step_ms:.2f} ms per bin")


HELD_SPEED_M_S = 0.3
"""The held push: a steady hand speed well inside the joystick's range (hand m/s)."""
HELD_DIRECTIONS_DEG = tuple(range(0, 360, 45))
REST_BINS = 50
"""Bins at rest before each push: the decoder's window is full of rest spiking."""
HELD_WINDOW_BINS = (15, 40)
"""The bins averaged after the push: 0.3-0.8 s at 20 ms (the push's bin is 0)."""
HELD_SPEED_TOLERANCE = 0.2
"""Issue 13's console acceptance: the decoded speed within 20% of the joystick's. Checked on
the mean over the directions: one push's ratio varies by 0.1-0.25 (sd over sampling seeds,
shipped models) with the sampled spikes alone, so a bound per push would fail by chance."""


def held_push(driver, direction_deg):
    """From rest, push the joystick to HELD_SPEED_M_S towards ``direction_deg`` and hold it
    until HELD_WINDOW_BINS have passed; the page's history from the reset, and the push's bin."""
    call(driver, "window.jenkins.reset()")
    wait_until(driver, f"window.jenkins.stats().bins >= {REST_BINS}", f"{REST_BINS} bins at rest")
    radius_px = driver.execute_script(
        "return document.getElementById('joystick').getBoundingClientRect().width / 2"
    )
    reach_px = HELD_SPEED_M_S / driver.execute_script("return window.jenkins.maxSpeed") * radius_px
    angle = math.radians(direction_deg)
    hold_joystick(
        driver, round(reach_px * math.cos(angle)), round(-reach_px * math.sin(angle)), drag_ms=0
    )
    pushed = f"Math.hypot(...b.joystick) > {HELD_SPEED_M_S / 2}"
    wait_until(
        driver,
        f"(() => {{ const h = window.jenkins.history({HISTORY_BINS});"
        f" const i = h.findIndex((b) => {pushed});"
        f" return i >= 0 && h.length > i + {HELD_WINDOW_BINS[1]}; }})()",
        f"{HELD_WINDOW_BINS[1]} bins after the push",
    )
    history = driver.execute_script(f"return window.jenkins.history({HISTORY_BINS})")
    joystick = np.array([b["joystick"] for b in history])
    return history, int(np.argmax(np.linalg.norm(joystick, axis=1) > HELD_SPEED_M_S / 2))


@pytest.mark.skipif(not (SHIPPED / "encoder.onnx").is_file(), reason="no shipped ONNX export yet")
def test_shipped_models_decode_a_held_push_at_the_joysticks_speed(browser, capsys):
    """Issue 13: a joystick pushed and held decodes, 0.3-0.8 s after the push, to a speed within
    20% of the joystick's (mean over eight directions), each in its direction; the cursor is the
    env's filter of the decoded velocity."""
    results = {}
    with serve(SHIPPED) as url:
        open_console(browser, url, seed=5)
        assert browser.execute_script("return window.jenkins.stats().filter") == "env"
        for direction in HELD_DIRECTIONS_DEG:
            history, push = held_push(browser, direction)
            release_joystick(browser)
            decoded = np.array([b["decoded"] for b in history])
            np.testing.assert_allclose(
                [b["cursor"] for b in history],
                python_cursor(cursor_filters()["env"], decoded),
                atol=1e-12,
            )
            window = slice(push + HELD_WINDOW_BINS[0], push + HELD_WINDOW_BINS[1])
            joystick = np.array([b["joystick"] for b in history])[window]
            results[direction] = (joystick, decoded[window])
    ratios = {}
    for direction, (joystick, decoded) in results.items():
        speed = np.linalg.norm(joystick, axis=1).mean()
        unit = joystick.mean(0) / np.linalg.norm(joystick.mean(0))
        ratios[direction] = np.linalg.norm(decoded, axis=1).mean() / speed
        along = (decoded @ unit).mean() / speed
        mean = decoded.mean(0)
        cosine = mean @ unit / (np.linalg.norm(mean) + 1e-12)
        report(
            capsys,
            f"shipped, held push at {speed:.3f} m/s towards {direction} deg: decoded speed "
            f"{ratios[direction]:.2f} x the joystick's, along it {along:.2f} x, cos {cosine:.2f}",
        )
        assert cosine > 0.9, f"{direction} deg: the decoded velocity {mean} points elsewhere"
    mean_ratio = np.mean(list(ratios.values()))
    report(capsys, f"shipped, held push: decoded speed {mean_ratio:.2f} x the joystick's (mean)")
    assert abs(mean_ratio - 1) <= HELD_SPEED_TOLERANCE, (
        f"the decoded speed is {mean_ratio:.2f} x the joystick's, outside 1 +- "
        f"{HELD_SPEED_TOLERANCE} (per direction: { {d: round(r, 2) for d, r in ratios.items()} })"
    )


CIRCLE_SPEED_M_S = 0.2
CIRCLE_PERIOD_S = 1.6
"""The joystick's circle: its cursor draws a 5 cm radius, inside the bounds even when a busy
machine slows the pointer's moves by half."""
CIRCLE_STEPS = 32
"""Pointer moves per revolution."""


def circle_joystick(driver, revolutions):
    """From rest, hold the joystick at CIRCLE_SPEED_M_S and turn it anticlockwise at
    CIRCLE_PERIOD_S a turn (chords of CIRCLE_STEPS a turn; one chain of actions, as a second
    chain would not keep the press); the caller releases it."""
    from selenium.webdriver import ActionChains
    from selenium.webdriver.common.by import By

    radius_px = driver.execute_script(
        "return document.getElementById('joystick').getBoundingClientRect().width / 2"
    )
    reach_px = (
        CIRCLE_SPEED_M_S / driver.execute_script("return window.jenkins.maxSpeed") * radius_px
    )
    angles = np.arange(round(revolutions * CIRCLE_STEPS) + 1) * 2 * np.pi / CIRCLE_STEPS
    points = np.round(reach_px * np.stack([np.cos(angles), -np.sin(angles)], 1)).astype(int)
    chain = ActionChains(driver, duration=round(1000 * CIRCLE_PERIOD_S / CIRCLE_STEPS))
    chain.move_to_element(driver.find_element(By.ID, "joystick")).click_and_hold()
    for dx, dy in np.diff(points, axis=0, prepend=0).tolist():
        chain.move_by_offset(dx, dy)
    chain.perform()


@pytest.mark.skipif(not (SHIPPED / "encoder.onnx").is_file(), reason="no shipped ONNX export yet")
def test_shipped_models_follow_a_joystick_circle(browser, tmp_path, capsys):
    """The decoded velocity turns with a joystick moved on a circle (the README's screenshot)."""
    with serve(SHIPPED) as url:
        open_console(browser, url, seed=5)
        call(browser, "window.jenkins.reset()")
        wait_until(
            browser, f"window.jenkins.stats().bins >= {REST_BINS}", f"{REST_BINS} bins at rest"
        )
        circle_joystick(browser, revolutions=2)
        screenshot(browser, tmp_path / "console.png")
        release_joystick(browser)
        history = browser.execute_script(f"return window.jenkins.history({HISTORY_BINS})")
    joystick = np.array([b["joystick"] for b in history])
    decoded = np.array([b["decoded"] for b in history])
    moving = np.linalg.norm(joystick, axis=1) > CIRCLE_SPEED_M_S / 2
    start = int(np.argmax(moving)) + HELD_WINDOW_BINS[0]
    joystick, decoded = joystick[start:][moving[start:]], decoded[start:][moving[start:]]
    cosines = np.sum(joystick * decoded, 1) / (
        np.linalg.norm(joystick, axis=1) * np.linalg.norm(decoded, axis=1) + 1e-12
    )
    ratio = np.linalg.norm(decoded, axis=1).mean() / np.linalg.norm(joystick, axis=1).mean()
    report(
        capsys,
        f"shipped, joystick circle ({CIRCLE_SPEED_M_S} m/s, {CIRCLE_PERIOD_S} s a turn, "
        f"{len(cosines)} bins): mean cos "
        f"{cosines.mean():.2f}, decoded speed {ratio:.2f} x the joystick's",
    )
    assert len(cosines) > CIRCLE_PERIOD_S * BINS_PER_S
    assert cosines.mean() > 0.5, "the decoded velocity does not turn with the joystick"


@pytest.mark.slow
def test_installed_wheel_console_runs_the_live_loop(browser, wheel_console, capsys):
    """`jenkins console` from the wheel alone (no checkout, no npm): every file loads and the
    shipped models decode a held joystick."""
    info = open_console(browser, wheel_console, seed=3)
    assert info["n_units"] == 192
    hold_joystick(browser, 90, 0)
    rate = bins_per_second(browser, 2.0)
    decoded, joystick = mean_decoded(browser, 50)
    release_joystick(browser)
    report(capsys, f"installed wheel, live loop: {rate:.1f} bins/s, decoded {decoded}")
    assert_paced(rate, 2.0)
    assert joystick[0] > 0.3 and np.all(np.isfinite(decoded))
    assert browser.find_element("id", "error").is_displayed() is False
