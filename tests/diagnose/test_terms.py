"""--with-term, term proposal, TOML effect files, and the simulator's off-registry effects."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.diagnose import diagnose, list_effects
from terrainctl.diagnose.effects import Registry, load_effects_file
from terrainctl.errors import InputError
from terrainctl.io import write_log
from terrainctl.simulate.testbed import simulate_testbed

runner = CliRunner()
TRUE_A = 0.01                      # testbed battery-sag default, 1/V
BATTERY_TERM = "DP += a*(battery_voltage - 24)*W"


@pytest.fixture(scope="module")
def battery_log():
    log, _ = simulate_testbed(seed=503, effects=[("battery-sag", {})], duration=15.0)
    return log


@pytest.fixture(scope="module")
def null_log():
    log, _ = simulate_testbed(seed=504, effects=[("battery-sag", {"a": 0.0})], duration=15.0)
    return log


def test_off_registry_simulator_effects_change_only_their_channel():
    plain, _ = simulate_testbed(seed=3, duration=5.0, loads=(30, 60, 90))
    zero, truth = simulate_testbed(seed=3, duration=5.0, loads=(30, 60, 90),
                                   effects=[("battery-sag", {"a": 0.0})])
    drag, _ = simulate_testbed(seed=3, duration=5.0, loads=(30, 60, 90),
                               effects=[("slip-drag", {})])
    for name in plain.channels:
        assert np.array_equal(plain[name].v, zero[name].v)
        if name != "drawbar_pull":
            assert np.array_equal(plain[name].v, drag[name].v)
    v = zero["battery_voltage"].v
    assert 22.0 < v.min() < v.max() < 26.0
    # slip drag lowers DP by c v_s^2 (largest at the top of the slip sweep)
    d = plain["drawbar_pull"].v - drag["drawbar_pull"].v
    assert d.min() >= 0 and 1.0 < d.max() < 2.5
    assert {"name": "battery-sag", "params": {"a": 0.0, "v_ref": 24.0}} in truth["effects"]


def test_with_term_fits_the_true_expression_jointly(battery_log):
    res = diagnose([battery_log], "soil", with_terms=[BATTERY_TERM], max_steps=1)
    d = res.to_dict()
    key = f"{BATTERY_TERM}.a"
    lo, hi = d["after"]["param_ci"][key]
    assert lo <= TRUE_A <= hi and hi - lo < 0.5 * TRUE_A
    assert d["with"] == [BATTERY_TERM]
    # the term carries most of the structure: held-out DP error falls by more than 40 %
    assert d["after"]["heldout_rmse"] < 0.6 * d["baseline"]["heldout_rmse"]
    shift = next(s for s in d["parameter_shifts"] if s["name"] == key)
    assert shift["before"] is None


def test_proposal_names_the_battery_and_reports_an_equation(battery_log):
    res = diagnose([battery_log], "soil", max_steps=1, propose=True)
    d = res.to_dict()
    terms = d["proposed_terms"]
    assert 1 <= len(terms) <= 3
    first = terms[0]
    assert "battery_voltage" in first["channels"] and first["output"] == "DP"
    (pn, pv), = first["params"].items()
    assert pv["ci"][0] < pv["value"] < pv["ci"][1]
    assert first["heldout_gain"] > 0.3
    assert d["proposal"]["heldout_rmse_after"] < 0.6 * d["proposal"]["heldout_rmse_before"]
    assert "--with-term" in d["message"]
    # the printed expression is itself a valid --with-term
    again = diagnose([battery_log], "soil", max_steps=1, with_terms=[first["expression"]])
    assert again.to_dict()["after"]["heldout_rmse"] == pytest.approx(
        d["proposal"]["heldout_rmse_after"], rel=0.05)


def test_proposal_on_a_null_log_proposes_nothing(null_log):
    res = diagnose([null_log], "soil", max_steps=1, propose=True)
    d = res.to_dict()
    assert d["proposed_terms"] == []
    assert "holds nothing that passes the gates" in d["message"]
    assert d["proposal"]["library_size"] > 40


def _toml(tmp_path, body: str):
    p = tmp_path / "terms.toml"
    p.write_text(body)
    return p


GOOD_TOML = '''
[[effect]]
name = "battery-dp"
model = "soil"
expression = "DP += a*(battery_voltage - 24)*W"
description = "drawbar pull sags with the battery, in proportion to the load"
[effect.parameters.a]
start = 0.0
lower = -0.1
upper = 0.1
unit = "1/V"
'''


def test_toml_effects_are_listed_and_screened_like_builtins(tmp_path, battery_log):
    f = _toml(tmp_path, GOOD_TOML)
    effs = list_effects("soil", [str(f)])
    mine = [e for e in effs if e.name == "battery-dp"]
    assert mine and mine[0].source == str(f) and mine[0].equation == GOOD_TOML.split('"')[5]
    assert len(effs) == len(list_effects("soil")) + 1
    res = diagnose([battery_log], "soil", effects_files=[str(f)], max_steps=1)
    assert res.verdict == "missing-effect" and res.effect == "battery-dp"
    c = next(c for c in res.candidates if c.name == "battery-dp")
    assert c.params["a"] == pytest.approx(TRUE_A, rel=0.25)
    r = runner.invoke(app, ["effects", "--model", "soil", "--effects-file", str(f)])
    assert r.exit_code == 0 and "battery-dp  (add;" in r.stdout
    assert "a: initial 0, bounds [-0.1, 0.1] 1/V" in r.stdout


@pytest.mark.parametrize("body,msg", [
    ("not toml [", "not valid TOML"),
    ("[[effect]]\nname = 'x'\nmodel = 'soil'\nexpression = 'DP += a*W'\n", "missing key 'parameters'"),
    (GOOD_TOML.replace("a*(battery", "a*(batery"), "unknown name 'batery_voltage'"),
    (GOOD_TOML.replace('model = "soil"', 'model = "tank"'), "model must be one of"),
    (GOOD_TOML.replace("start = 0.0", "start = 1.0"), "lower <= start <= upper"),
    (GOOD_TOML.replace("a*(", "b*("), "unknown name 'b'"),
    (GOOD_TOML.replace("(battery_voltage - 24)*W", "(battery_voltage - W)"), "cannot combine V and N"),
    (GOOD_TOML + "\n[extra]\n", "nothing else"),
])
def test_bad_toml_files_are_input_errors(tmp_path, body, msg):
    f = _toml(tmp_path, body)
    with pytest.raises(InputError, match=msg):
        load_effects_file(f, Registry())


def test_cli_with_term_errors_and_json(tmp_path, null_log):
    path = tmp_path / "tb.csv"
    write_log(null_log, path, "csv")
    wheel = ["--wheel-radius", "0.1", "--wheel-width", "0.1"]   # no sidecar: a real log's case
    r = runner.invoke(app, ["diagnose", str(path), *wheel, "--with-term", "DP -= a*(W"])
    assert r.exit_code == 2 and "column 9" in r.stderr and "Traceback" not in r.stderr
    r = runner.invoke(app, ["diagnose", str(path), *wheel, "--with-term", "DP -= os.system(1)"])
    assert r.exit_code == 2 and "column 7" in r.stderr
    r = runner.invoke(app, ["diagnose", str(path), *wheel, "--with-term", "DP += a*motor_current"])
    assert r.exit_code == 4 and "motor_current" in r.stderr
    r = runner.invoke(app, ["diagnose", str(path), *wheel, "--with-term", "DP += a*W + battery_voltage"])
    assert r.exit_code == 2 and "must be N" in r.stderr
    r = runner.invoke(app, ["diagnose", str(path), *wheel, "--max-steps", "1", "--json",
                            "--with-term", BATTERY_TERM])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["with"] == [BATTERY_TERM] and d["after"] is not None
    assert d["proposed_terms"] == [] and d["proposal"] is None
    # the null log's coefficient is consistent with zero
    lo, hi = d["after"]["param_ci"][f"{BATTERY_TERM}.a"]
    assert lo < 0 < hi


def test_report_table_of_proposed_terms():
    from terrainctl.report.diagnose import _proposal_table
    prop = {"output": "DP", "library_size": 58, "heldout_rmse_before": 0.9,
            "heldout_rmse_after": 0.4,
            "terms": [{"equation": "DP += a1 (smooth(battery_voltage) - 23.8 V) W",
                       "params": {"a1": {"value": 0.0098, "ci": [0.009, 0.0106], "unit": "1/V"}},
                       "heldout_gain": 0.8, "p_adj": 1e-9, "delta_bic": -900.0,
                       "folds_improved_active": 8, "folds_active": 8}]}
    t = _proposal_table({"proposal": prop}, "N")
    assert t.rows[0][0].startswith("DP += a1") and "1/V" in t.rows[0][1] and t.rows[0][2] == "+80.0"
    assert "0.9 -> 0.4 N" in t.caption
    assert _proposal_table({"proposal": None}, "N") is None


def test_docs_example_toml_loads():
    from pathlib import Path
    f = Path(__file__).resolve().parents[2] / "docs" / "examples" / "battery_sag_terms.toml"
    effs = load_effects_file(f, Registry())
    assert [e.name for e in effs] == ["battery-dp", "slip-drag"]
    assert effs[1].mode == "add" and effs[1].parameters["c"][3] == "N*s^2/m^2"


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from terrainctl.errors import TerrainctlError  # noqa: E402

_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-5, 5),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=30),
                    st.sampled_from(["soil", "mcr", "DP += a*W", "a", "1/V", "DP *= 1 + a*slip"]))
_PARAM = st.dictionaries(st.sampled_from(["start", "lower", "upper", "unit", "scale", "x"]),
                         _VALUES, max_size=5)
_ENTRY = st.dictionaries(
    st.sampled_from(["name", "model", "expression", "description", "parameters", "output", "k"]),
    st.one_of(_VALUES, st.dictionaries(st.sampled_from(["a", "b", "c"]), _PARAM, max_size=2)),
    max_size=7)


@settings(max_examples=100, deadline=None)
@given(_ENTRY)
def test_term_file_entries_are_accepted_or_refused_as_input_errors(entry):
    from terrainctl.diagnose.termfile import _effect
    try:
        eff = _effect(entry, "f.toml: [[effect]] #1", "f.toml")
    except InputError:
        return
    except TerrainctlError as exc:          # expression errors (exit 2) become exit 3 in the loader
        assert exc.exit_code in (2, 4)
        return
    eff.validate()
    assert set(eff.parameters) == set(entry["parameters"])


@pytest.mark.slow
def test_proposal_replicates_battery_and_null():
    """A few replicates beyond benchmarks/term_proposal.py's seeds: the battery term is found
    with its channel on every battery log, nothing on any null log (docs/diagnose.md)."""
    for seed in range(900, 904):
        log, _ = simulate_testbed(seed=seed, effects=[("battery-sag", {})], duration=15.0)
        terms = diagnose([log], "soil", max_steps=1, propose=True).to_dict()["proposed_terms"]
        assert terms and "battery_voltage" in terms[0]["channels"], seed
        log, _ = simulate_testbed(seed=seed, effects=[("battery-sag", {"a": 0.0})], duration=15.0)
        assert diagnose([log], "soil", max_steps=1, propose=True).to_dict()["proposed_terms"] == []


def test_finalists_take_at_most_two_terms_per_channel():
    from terrainctl.diagnose.terms import FINALISTS, PER_CHANNEL, LibraryTerm, _finalists
    lib = [LibraryTerm(f"x{k}", f"x{k}", (ch,), ()) for k, ch in
           enumerate(["temp", "temp", "temp", "W", "batt", "z", "batt", "v", "s", "o", "q", "r"])]
    p = [1e-9 * (k + 1) for k in range(len(lib))]
    got = _finalists(list(range(len(lib))), p, lib)
    assert 2 not in got and 6 in got            # the third 'temp' variant gives way
    assert len(got) == FINALISTS and PER_CHANNEL == 2
    chans = [lib[i].channels[0] for i in got]
    assert max(chans.count(c) for c in set(chans)) <= PER_CHANNEL


def test_library_gate_holds_library_terms_to_the_library_bar():
    from terrainctl.diagnose.engine import Candidate
    from terrainctl.diagnose.gates import DEFAULT_GATES
    from terrainctl.diagnose.terms import LIBRARY_MIN_GAIN, library_gate

    def cand(gain: float, passes: bool, reason: str) -> Candidate:
        return Candidate("t", gain, 1e-6, 1e-5, -50.0, 8, 8, False, {}, "hac", -0.1,
                         passes=passes, reason=reason)

    between = cand(0.5 * (DEFAULT_GATES.min_gain + LIBRARY_MIN_GAIN), True, "passes all three gates")
    library_gate(between)
    assert not between.passes and between.reason.endswith("(library bar)")
    big = cand(2 * LIBRARY_MIN_GAIN, True, "passes all three gates")
    library_gate(big)
    assert big.passes and big.reason == "passes all three gates"
    # the engine's own gain clause is replaced, the other failures are kept in order
    low = cand(0.01, False, "score test p_adj 0.2 >= 0.05; held-out gain 1.0 % <= 2.5 %; "
                            "delta BIC -3.0 >= -10")
    library_gate(low)
    assert low.reason == ("score test p_adj 0.2 >= 0.05; held-out gain 1.0 % <= 10 % (library "
                          "bar); delta BIC -3.0 >= -10")


def test_null_testbed_log_gets_no_load_proxy_term():
    """Seed 554 of the benchmark's null-soil case: time_in_run * W (a proxy of the slip program
    times the load) passed every engine gate at +3.4 % held-out gain on the soil fit's own
    misfit, and was proposed; the library bar stops it."""
    from terrainctl.diagnose.adapters import SoilAdapter
    from terrainctl.diagnose.terms import LIBRARY_MIN_GAIN
    min_gain = SoilAdapter.gates.min_gain
    log, _ = simulate_testbed(seed=554, effects=[("battery-sag", {"a": 0.0})], duration=15.0)
    d = diagnose([log], "soil", max_steps=1, propose=True).to_dict()
    assert d["proposal"]["terms"] == [] and d["proposed_terms"] == []
    only_bar = [r for r in d["proposal"]["steps"][0]
                if min_gain < r["heldout_gain"] <= LIBRARY_MIN_GAIN
                and r["reason"].endswith("(library bar)") and ";" not in r["reason"]]
    assert only_bar, d["proposal"]["steps"][0]
