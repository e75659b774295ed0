import io

from sitl_sim.campaign.progress import Progress, format_progress


def test_rate_and_eta_come_from_this_runs_pace() -> None:
    text = format_progress(done=10, total=50, skipped=10, errors=0, elapsed_s=60.0)
    assert "20/50" in text
    assert "10.0/min" in text
    assert "ETA 0:03:00" in text  # 30 left at 10 per minute


def test_eta_unknown_before_the_first_landing_and_errors_shown() -> None:
    assert "ETA --:--:--" in format_progress(done=0, total=5, skipped=0, errors=0, elapsed_s=3.0)
    assert "2 errors" in format_progress(done=3, total=5, skipped=0, errors=2, elapsed_s=3.0)


def test_non_interactive_progress_writes_a_bounded_number_of_lines() -> None:
    stream = io.StringIO()
    t_s = [0.0]
    progress = Progress(total=200, skipped=0, stream=stream, clock=lambda: t_s[0], interactive=False)
    progress.start()
    for _ in range(200):
        t_s[0] += 1.0
        progress.update(error=False)
    progress.finish()
    lines = stream.getvalue().splitlines()
    assert 20 <= len(lines) <= 22
    assert lines[-1].startswith("[" + "#" * 24 + "] 200/200")
    assert "60.0/min" in lines[-1]


def test_a_slow_campaign_still_reports_after_a_quiet_minute() -> None:
    stream = io.StringIO()
    t_s = [0.0]
    progress = Progress(total=400, skipped=0, stream=stream, clock=lambda: t_s[0], interactive=False)
    for minutes in (0.5, 1.2, 1.5, 2.5):
        t_s[0] = 60.0 * minutes
        progress.update(error=False)
    assert [line.split("]")[1].split()[0] for line in stream.getvalue().splitlines()] == ["2/400", "4/400"]


def test_progress_shows_the_workers_count() -> None:
    assert "  3 workers" in format_progress(done=1, total=5, skipped=0, errors=0, elapsed_s=3.0, workers=3)
    assert "worker" not in format_progress(done=1, total=5, skipped=0, errors=0, elapsed_s=3.0)
    assert format_progress(done=1, total=5, skipped=0, errors=1, elapsed_s=3.0, workers=1).endswith(
        "1 worker  1 error"
    )
