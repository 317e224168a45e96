"""The simulated benchmark: the success check, the oracle, lessons and the runner (its
backends: a process pool, Ray tasks)."""

from partwarp.bench.config import ORACLE, BenchConfig, TrialResult
from partwarp.bench.distributed import RayBackend
from partwarp.bench.lessons import Bench, Lesson, Trainer, prepare
from partwarp.bench.oracle import expert_demonstration, oracle_placement
from partwarp.bench.results import read_results
from partwarp.bench.runner import Backend, ProcessBackend, run_benchmark
from partwarp.bench.success import FAILURES, Outcome, check_placement
from partwarp.bench.summary import MethodSummary, demo_table, summarize, summary_table
from partwarp.bench.trial import RowDetails, TrialDetails, run_trial, run_trial_details

__all__ = ["FAILURES", "ORACLE", "Backend", "Bench", "BenchConfig", "Lesson", "MethodSummary",
           "Outcome", "ProcessBackend", "RayBackend", "RowDetails", "Trainer", "TrialDetails",
           "TrialResult", "check_placement", "demo_table", "expert_demonstration",
           "oracle_placement", "prepare", "read_results", "run_benchmark", "run_trial",
           "run_trial_details", "summarize", "summary_table"]
