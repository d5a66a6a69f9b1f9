"""Shared fixtures: one short default road run, simulated once per test session.

Every test derives its expectations from the config it runs (never from hard-coded simulation
output), so the defaults in :data:`milrig.config.SCHEMA` may change without touching the tests.
"""

from __future__ import annotations

import os

import pytest
import typer.testing
from hypothesis import settings

from milrig import _process

# One BLAS thread in each test process, as the milrig command and its workers run
# (milrig._process.limit_blas_threads; the environment is read when numpy loads, so this comes
# before anything imports it, and the test workers and the commands they start inherit it): the
# suite's parallelism is its xdist workers, one per core, and a BLAS pool per worker only spins
# on the core the other worker is using (tests/test_identify.py and test_identify_levels.py on
# 2 workers, 2026-12-24: 60.6-70.9 CPU-s with OpenBLAS's default of a thread per core, 53.6-54.3
# with one). A user's own thread count is kept; the tests of the rule clear it themselves.
_process.limit_blas_threads()
# and the command's collector thresholds (milrig._process.tune_gc), see pytest_collection_finish
_process.tune_gc()

from milrig import config  # noqa: E402 - numpy loads here, after the BLAS threads are set
from milrig.sim.run import simulate  # noqa: E402

# Property tests draw the same examples on every run (CI must not turn red on a new random draw);
# run with HYPOTHESIS_PROFILE=explore to search afresh.
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# No progress lines in the commands the tests run (each would otherwise print them whenever it
# compiles, which on a cold numba cache is whichever test comes first); the tests of progress
# itself (test_console.py) remove this.
os.environ.setdefault("MILRIG_PROGRESS", "0")

# Under pytest-xdist every core already runs a test worker: the commands and functions the tests
# run without --workers run their runs in the worker's own process (milrig.sweeps.batch
# .default_workers), which keeps the kernels it loaded for the next test, instead of forking a
# pool per call that loads them again. The tests of the pools pass --workers or clear this.
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("MILRIG_WORKERS", "1")

# typer's CliRunner builds the click command from the app on every invoke (~25 ms of CPU, most of
# an in-process command's time: 2300 invokes in test_config.py alone); a process running milrig
# builds it once. Built once per app here too, and again whenever a callback of the app changed
# (a test that replaces a command's function gets a command built from it).
_typer_get_command = typer.testing._get_command
_built: dict = {}


def _callbacks(app) -> tuple:
    cb = app.registered_callback
    return (id(app), id(cb.callback) if cb is not None else None,
            tuple(id(c.callback) for c in app.registered_commands),
            tuple((id(g.callback), _callbacks(g.typer_instance)) for g in app.registered_groups))


def _get_command_once(app):
    key = _callbacks(app)
    if key not in _built:
        _built[key] = _typer_get_command(app)
    return _built[key]


typer.testing._get_command = _get_command_once


def pytest_collection_finish(session):
    """The collected tests, the imported modules and the rest of what exists now live as long
    as the process: moved to the collector's permanent generation (``gc.freeze``), so that a
    full collection no longer traverses them (a test worker of `make test` ends with some
    600 000-700 000 objects; its 21-22 full collections took 8 s). With the command's thresholds
    (above), the collector's time per worker of `make test` went from 9.6-9.8 s to 3.5-4.4 s
    of the workers' ~240 CPU-s, and of `make test-fast` from 2.4-3.2 s to 1.3 s (timed with
    ``gc.callbacks``, 2026-12-24)."""
    import gc

    gc.collect()
    gc.freeze()


# 12 s covers one full 10 s road period after the 1 s warm-up and takes ~40 ms once compiled.
SHORT_DURATION = 12.0


@pytest.fixture(scope="session")
def short_cfg():
    """The default configuration, shortened to ``SHORT_DURATION`` seconds."""
    return config.replace(config.load(), sim__duration=SHORT_DURATION)


@pytest.fixture(scope="session")
def short_run(short_cfg):
    """The default road run (``short_cfg``), simulated once."""
    return simulate(short_cfg)



# --- running in parallel (pytest-xdist; `make test` runs `pytest -n logical --dist loadgroup`) ---
#
# A module-scoped fixture is computed once per worker process that runs a test reading it. So
# that the expensive ones (an identification, `reproduce all`, a cluster, ...) are computed once,
# the tests of a module that read a fixture defined in that module with module scope form one
# xdist group and run on one worker; every other test is scheduled on its own. Long modules are
# split into groups that share nothing (SPLIT), modules whose shared fixtures are cheap are not
# grouped (CHEAP), and the groups start first, longest first (LONGEST_FIRST), so that no long
# group is left for the end.
#
# `make test-fast` leaves out the tests marked ``slow``: those of the modules and tests in SLOW.

CHEAP = {"test_corpus.py", "test_config.py"}


def _heldout_group(item) -> str:
    # the two sets of held-out rigs share no computation: one group each
    spec = getattr(item, "callspec", None)
    return "default-plant" if spec is not None and spec.params.get("results") == "default-plant" \
        else "no-ripple"


def _identify_group(item) -> str:
    # the command's runs on the paper rig's log, apart from the library's identification
    return "cli" if "paper_csv" in item.fixturenames else "library"


SPLIT = {"test_identify_heldout.py": _heldout_group, "test_identify.py": _identify_group}

# modules, longest first by measured time of their groups
LONGEST_FIRST = ["test_identify_heldout.py", "test_identify.py", "test_identify_kinds.py",
                 "test_reproduce.py", "test_validate.py", "test_sweep.py", "test_sweep_dask.py"]

# `make test-fast`: the tests marked slow are left out - whole modules (those above, and modules
# whose shared fixture alone takes seconds) and single tests (every parameter of the function)
# that take more than about 2 s of CPU each; what is left is 4564 tests in about 30 s on 2 cores
SLOW_MODULES = {*LONGEST_FIRST, "test_identify_levels.py", "test_improvements.py",
                "test_robustness.py", "test_jit.py", "test_export.py", "test_startup.py",
                "test_browser.py", "test_convergence.py", "test_notebook.py", "test_paper.py",
                "test_deploy.py", "test_views.py", "test_figure_audit.py", "test_hostile.py"}
SLOW_TESTS = {
    "test_api.py::test_identify_from_a_run_is_identify_of_its_trace",
    "test_api.py::test_reproduce_table2_judges_the_claims",
    "test_readme.py::test_every_readme_command_works_as_written_from_another_folder",
    "test_log_info.py::test_identify_refuses_a_stroke_in_mm_read_as_m_and_identifies_it_with_units",
    "test_rest.py::test_identify_takes_a_milrig_run_log_with_rest",
    "test_rest.py::test_a_replay_of_a_run_with_rest_reproduces_its_compensator_and_scoring",
    "test_outputs.py::test_run_into_a_used_folder_removes_the_previous_runs_files",
    "test_outputs.py::test_sigterm_during_a_run_leaves_the_previous_result",
    "test_outputs.py::test_stdout_on_a_full_device_is_one_line",
    "test_logs.py::test_replayed_export_gives_the_loops_u_comp",
    "test_logs.py::test_replay_of_an_uncompensated_config_says_so",
    "test_ctarget.py::test_c_replays_the_loops_own_trace_bit_for_bit",
    "test_ctarget.py::test_simulated_sine_runs_bit_equal",
    "test_io.py::test_figures_from_a_read_back_trace",
    "test_io.py::test_run_figures_compensated",
    "test_bad_options.py::test_a_name_too_long_is_one_line",
    "test_log_info.py::test_forces_in_kn_read_as_n_are_warned_about",
    "test_compare.py::test_rows_equal_single_runs",
    "test_standard_compensators.py::test_output_always_finite_and_bounded",
    "test_logs.py::test_a_multi_rate_log_reads_the_same_whatever_the_hash_order",
    "test_outputs.py::test_an_unwritable_home_adds_no_line_of_matplotlib",
    "test_outputs.py::test_a_folder_where_a_result_file_goes_leaves_the_previous_result_and_names_the_file",
    "test_views.py::test_identify_writes_the_view_with_its_prediction",
    "test_views.py::test_compare_writes_every_kinds_e2",
    # measured 2026-12-24 in `make test-fast` (2 cores, shared): seconds of CPU each
    "test_compare_map.py::test_identified_tuning_runs_the_pipeline",
    "test_compare_map.py::test_tiny_map_writes_its_files",
    "test_console.py::test_a_cold_numba_cache_is_said_and_the_wait_counted",
    "test_console.py::test_a_resumed_sweep_in_a_log_says_what_it_found",
    "test_structure.py::test_a_flexible_structure_changes_the_run_and_stays_bounded",
    "test_structure.py::test_chunked_run_equals_the_whole_run_with_a_flexible_structure",
    "test_structure.py::test_emulated_structure_is_the_rig_loops_emulated_system",
    "test_structure.py::test_run_out_draws_the_structure_figure_for_a_flexible_structure",
    "test_rig.py::test_chunked_simulate_equals_whole_run",
    "test_compensator.py::test_output_always_finite_and_bounded",
    "test_kinds.py::test_chunked_replay_equals_one_replay",
    "test_replay.py::test_cli_uses_the_config_recorded_in_the_log",
    "test_ctarget.py::test_fault_streams_bit_equal",
    "test_api.py::test_run_plot_draws_the_figures_of_run_out_and_save_writes_them",
    "test_friction_models.py::test_general_kernel_is_the_classic_kernel_at_neutral_levels",
    "test_shown.py::test_run_without_e1_leaves_it_out_everywhere",
    "test_shown.py::test_compensated_run_with_out_prints_change_against_none",
    "test_calibration.py::test_calibrate_sensitivity_writes_the_table_and_figure",
    "test_calibration.py::test_the_sensitivity_tables_hold_every_setting_and_each_number",
    "test_design.py::test_discretize_matches_scipy_expm",
    "test_rest.py::test_identify_refuses_a_milrig_run_log_without_rest",
    "test_api.py::test_compare_equals_the_command",
    "test_plant_replay.py::test_replay_without_the_jit_is_the_same",
    "test_console.py::test_plain_progress_says_that_the_command_started",
    "test_compare.py::test_compare_command_writes_table_json_and_figures",
    "test_shaped.py::test_profile_learns_in_the_direction_of_the_error_and_by_at_most_the_gain",
    "test_batch.py::test_ctrl_c_stops_the_workers_at_once",
    "test_interface.py::test_control_alone_builds_any_kind_without_the_simulation",
    "test_io.py::test_run_figures",
    "test_corpus.py::test_a_real_process_prints_one_line",
    "test_outputs.py::test_stdout_closed_from_the_start_is_not_a_traceback",
    "test_outputs.py::test_a_pipe_closed_before_the_output_is_not_an_error",
    "test_harm.py::test_jit_equals_no_jit",
    "test_ctarget.py::test_bit_equal_at_other_optimisation_levels",
    "test_plant.py::test_passive_load_cell_never_gains_energy",
    "test_structure.py::test_flexible_rig_jit_equals_nojit",
}


# single tests (no shared fixture) that take half a minute or more of one worker in `make test`
LONG_SINGLE = {
    "test_readme.py::test_every_readme_command_works_as_written_from_another_folder",
    "test_compare_map.py::test_identified_tuning_runs_the_pipeline",
    "test_console.py::test_a_cold_numba_cache_is_said_and_the_wait_counted",
}


def _shared_group(item) -> str | None:
    """The xdist group of a test that reads a module-scoped fixture of its module, else None."""
    module = item.path.name
    if module in CHEAP or not hasattr(item, "_fixtureinfo"):
        return None
    defs = item._fixtureinfo.name2fixturedefs
    shared = [name for name in item.fixturenames if name in defs
              and defs[name][-1].scope == "module" and defs[name][-1].baseid.endswith(module)]
    if not shared:
        return None
    split = SPLIT.get(module)
    return module.removesuffix(".py") + (f":{split(item)}" if split else "")  # no "]" (xdist)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_MODULES or \
                f"{item.path.name}::{item.originalname}" in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
    if not config.pluginmanager.hasplugin("xdist"):
        return
    groups = {}
    for item in items:
        group = _shared_group(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
            groups[item] = group
    # grouped tests first (their module's rank in LONGEST_FIRST, then the rest), each group's
    # tests in their order; then the long single tests (LONG_SINGLE), so that none is left for
    # the end; then every other test in its order
    rank = {m: i for i, m in enumerate(LONGEST_FIRST)}
    order = {item: i for i, item in enumerate(items)}

    def key(it):
        if it in groups:
            return (0, rank.get(it.path.name, len(rank)), groups[it], order[it])
        return (1 if f"{it.path.name}::{it.originalname}" in LONG_SINGLE else 2, 0, "", order[it])

    items.sort(key=key)


# --- a cold numba cache (a clean clone, as CI): compiled once before the workers start ---------

def _test_workers(config) -> int:
    """The test workers of this run (pytest-xdist's -n; 0 without it)."""
    if not config.pluginmanager.hasplugin("xdist"):
        return 0
    n = config.getoption("numprocesses", None)
    if n in ("logical", "auto"):
        return os.cpu_count() or 1
    return int(n or 0)


def _cold_cache() -> bool:
    """Whether the rig's loop or the compensators' replay loop has nothing in numba's cache."""
    from milrig import _jit
    from milrig.control import streaming  # noqa: F401 - registers its loop
    from milrig.sim import rig  # noqa: F401

    _jit.load_numba()
    return _jit.first_use_compiles() is True


def pytest_sessionstart(session):
    """In the xdist controller of a run over whole folders (the suite, not a file or a test)
    on a cold numba cache: tests/warm.py's jobs, split over one process per worker, before
    the workers start (xdist starts them after this hook)."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    config = session.config
    n = _test_workers(config)
    if os.environ.get("PYTEST_XDIST_WORKER") or n < 2 \
            or not all(Path(a).is_dir() for a in config.args) or not _cold_cache():
        return
    say = config.pluginmanager.get_plugin("terminalreporter").write_line
    say(f"numba's cache is cold: compiling the kernels most tests use first, in {n} processes "
        "(tests/warm.py)")
    t0 = time.monotonic()
    warm = str(Path(__file__).with_name("warm.py"))
    procs = [subprocess.Popen([sys.executable, warm, str(i), str(n)]) for i in range(n)]
    codes = [p.wait() for p in procs]
    say(f"compiled in {time.monotonic() - t0:.0f} s (exit codes {codes})")
