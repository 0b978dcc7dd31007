"""The README's speed table, written from a benchmark results file.

    python benchmarks/table.py [benchmarks/results.json] [--shadow benchmarks/shadow_results.json]
        [--skipping benchmarks/skipping_results.json]

Prints a Markdown table of the headline keys of ``run.py`` (and ``shadow.py``, ``skipping.py``), each with what
it measures; paste it into the README's Speed section. Keys missing from the file are skipped.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent

# (key path, unit, what it measures)
ROWS = (
    (("step_ms_median",), "ms", "controller step as the LeafSystem runs it (paper hand, reduced Problem 6, fast)"),
    (("gh_ms_median",), "ms", "  of which G, H and the basis from the plant state"),
    (("solve_ms_median",), "ms", "  of which coefficient updates + Drake `Solve` (Clarabel)"),
    (("step_default_ms_median",), "ms", "the same step with `fast=False` (x-form, Clarabel defaults, SVD bases)"),
    (("rebuild_ms_median",), "ms", "the program rebuilt every step"),
    (("cvxpy_ms_median",), "ms", "cvxpy with Parameters, x-form, solve only"),
    (("cvxpy_z_ms_median",), "ms", "cvxpy with Parameters, reduced form, solve only"),
    (("raw_clarabel_ms_median",), "ms", "raw `clarabel` API, built once, `update()` each step, same form and settings"),
    (("ratio_cvxpy_over_step",), "×", "(G/H part + cvxpy) over our step"),
    (("ratio_solve_over_raw",), "×", "our solve part over raw Clarabel"),
    (("warm_loop", "step_ms_median"), "ms", "the step in a tight loop (blocks of 25 steps, caches warm)"),
    (("real_time_factor_1khz",), "", "closed loop `simulate()`, SAP, 1 kHz control (median of runs)"),
    (("plant_only_rtf",), "", "the plant alone holding constant torques (the floor)"),
    (("max_abs_dev_x_N",), "N", "largest force difference of the fast step from the default solve"),
)
SHADOW_ROWS = (
    (("shadow_step_ms_median",), "ms", "controller step on the closed Shadow grasp (couplings, 2 idle actuators)"),
    (("shadow_real_time_factor",), "", "Shadow closed loop `simulate()`, SAP, 1 kHz control"),
    (("shadow_plant_only_rtf",), "", "the Shadow plant alone holding the grasp's first command"),
    (("shadow_real_time_factor_skipping",), "", "Shadow closed loop with `solve_skipping=True`"),
    (("shadow_kept_fraction",), "", "  its steps that kept the previous optimum"),
    (("shadow_rtf_without_solve",), "", "Shadow closed loop with the solve time taken out (the floor skipping nears)"),
)

SKIPPING_ROWS = (
    (("controller", "step_skip_ms_median"), "ms", "controller step, `solve_skipping=True` (paper hand, whole update)"),
    (("controller", "step_every_ms_median"), "ms", "  its twin solving every step, same inputs, same run"),
    (("controller", "kept_fraction"), "", "  steps that kept the previous optimum"),
    (("controller", "max_force_dev_N"), "N", "  largest force difference from the twin (tolerance 0.05 N)"),
    (("ratio_step_over_raw",), "×", "skipping step over a raw Clarabel solve, same run (target <= 1)"),
    (("ratio_cvxpy_over_step",), "×", "cvxpy (reduced form) over the skipping step (target >= 12)"),
    (("ratio_skipper_path_over_raw",), "×", "  the skipper's own path (G/H + certificate or solve) over raw Clarabel"),
    (("controller", "ratio_robust_over_plain_step"), "×", "controller step with `robust=True` over the plain one"),
)


def _get(data: dict, path):
    for key in path:
        if not isinstance(data, dict) or key not in data:
            return None
        data = data[key]
    return data


def _fmt(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.3e}"


def table(results: dict, rows=ROWS) -> list[str]:
    lines = []
    for path, unit, what in rows:
        value = _get(results, path)
        if value is not None:
            lines.append(f"| {what} | {_fmt(value)} {unit} | `{'.'.join(path)}` |".replace("  |", " |"))
    return lines


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", nargs="?", default=str(HERE / "results.json"))
    ap.add_argument("--shadow", default=str(HERE / "shadow_results.json"))
    ap.add_argument("--skipping", default=str(HERE / "skipping_results.json"))
    args = ap.parse_args(argv)
    res = json.loads(Path(args.results).read_text())
    m = res.get("machine", {})
    lines = [f"From `{Path(args.results).name}`: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, Python "
             f"{m.get('python', '?')}, Drake {m.get('drake', '?')}, {res.get('steps', '?')} steps.", "",
             "| what | median | key |", "|---|---|---|", *table(res)]
    shadow = Path(args.shadow)
    if shadow.is_file():
        lines += table(json.loads(shadow.read_text()), SHADOW_ROWS)
    skipping = Path(args.skipping)
    if skipping.is_file():
        lines += table(json.loads(skipping.read_text()), SKIPPING_ROWS)
    text = "\n".join(lines)
    print(text)
    return text


if __name__ == "__main__":
    main()
