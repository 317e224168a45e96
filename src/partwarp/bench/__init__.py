"""The simulated benchmark: tasks, the success check, the oracle, lessons and the runner."""

from partwarp.bench.config import ORACLE, BenchConfig, TrialResult
from partwarp.bench.expert import expert_demonstration, oracle_placement
from partwarp.bench.lessons import Bench, Lesson, Trainer, prepare
from partwarp.bench.runner import (
    RowDetails,
    TrialDetails,
    read_results,
    run_benchmark,
    run_trial,
    run_trial_details,
)
from partwarp.bench.success import FAILURES, Outcome, check_placement
from partwarp.bench.summary import MethodSummary, demo_table, summarize, summary_table
from partwarp.bench.tasks import TASKS, Scene, Task, get_task, sample_scene

__all__ = ["FAILURES", "ORACLE", "TASKS", "Bench", "BenchConfig", "Lesson", "MethodSummary",
           "Outcome", "RowDetails", "Scene", "Task", "Trainer", "TrialDetails", "TrialResult",
           "check_placement", "demo_table", "expert_demonstration", "get_task",
           "oracle_placement", "prepare", "read_results", "run_benchmark", "run_trial",
           "run_trial_details", "sample_scene", "summarize", "summary_table"]
