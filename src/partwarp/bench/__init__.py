"""The simulated benchmark: tasks, the success check, the oracle and the runner."""

from partwarp.bench.expert import expert_demonstration, oracle_placement
from partwarp.bench.runner import (
    ORACLE,
    Bench,
    BenchConfig,
    MethodSummary,
    RowDetails,
    Trainer,
    TrialDetails,
    TrialResult,
    prepare,
    read_results,
    run_benchmark,
    run_trial,
    run_trial_details,
    summarize,
    summary_table,
)
from partwarp.bench.success import FAILURES, Outcome, check_placement
from partwarp.bench.tasks import TASKS, Scene, Task, get_task, sample_scene

__all__ = ["FAILURES", "ORACLE", "TASKS", "Bench", "BenchConfig", "MethodSummary", "Outcome",
           "RowDetails", "Scene", "Task", "Trainer", "TrialDetails", "TrialResult",
           "check_placement", "expert_demonstration", "get_task", "oracle_placement", "prepare",
           "read_results", "run_benchmark", "run_trial", "run_trial_details", "sample_scene",
           "summarize", "summary_table"]
