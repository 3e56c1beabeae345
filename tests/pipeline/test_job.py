"""pipeline.job, the former home of the job, still gives the names users import from it."""
from __future__ import annotations


def test_job_reexports_the_public_names_from_their_homes():
    import pipeline
    import pipeline.analysis
    import pipeline.figures
    import pipeline.job as job
    import pipeline.parameters
    import pipeline.result

    assert set(job.__all__) == {"analyze", "Result", "PARAMETERS", "check_parameter", "FIGURE_NAMES"}
    assert job.analyze is pipeline.analysis.analyze is pipeline.analyze
    assert job.Result is pipeline.result.Result is pipeline.Result
    assert job.PARAMETERS is pipeline.parameters.PARAMETERS
    assert job.check_parameter is pipeline.parameters.check_parameter
    assert job.FIGURE_NAMES is pipeline.figures.FIGURE_NAMES
