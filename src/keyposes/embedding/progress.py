"""t-SNE progress that tells the truth: an estimate from a measured rate, then a bar with an ETA.

:func:`keyposes.embedding.embed` calls its ``progress(iteration, n_iterations)`` with
``(0, n)`` when the optimisation starts (the PCA pre-reduction and the affinities are done),
after 10 iterations, every ``progress_every`` iterations and with ``(n, n)`` at the end.
:class:`TsneProgress` turns those calls into

* one line when the optimisation starts: frames, iterations, how long the preparation took;
* one line after the first 10 iterations: the expected optimisation time from their rate,
  and one at the next report (iteration 50), refined from the rate after those first ones
  (which carry one-time costs); measured against the actual times in ``docs/method.md``
  ("Long takes");
* a ``tqdm`` bar on stderr whose ETA comes from the rate measured so far.

It is silent unless enabled: by default only when its stream is a terminal, so that logs,
pipes and batch runs stay clean (``enabled=True`` forces it, ``False`` silences it, as
``--quiet`` does). Without ``tqdm`` installed the bar is replaced by a line every 10 %.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any

__all__ = ["TsneProgress", "expected_seconds"]


def expected_seconds(iterations_done: int, seconds: float, n_iterations: int) -> float:
    """Seconds the whole optimisation takes at the rate measured so far.

    Parameters
    ----------
    iterations_done : int
        Iterations measured (> 0).
    seconds : float
        Wall time they took.
    n_iterations : int
        Total iterations of the schedule.
    """
    if iterations_done <= 0:
        raise ValueError("need at least one measured iteration")
    return float(seconds) / iterations_done * n_iterations


class TsneProgress:
    """A ``progress`` callable for :func:`keyposes.embedding.embed` (t-SNE).

    Parameters
    ----------
    label : str
        Printed before every line (e.g. the clip's file name).
    n_frames : int, optional
        Frames embedded, printed in the first line.
    enabled : bool or None, default None
        ``None``: only when ``stream`` is a terminal. ``True``: always. ``False``: never.
    stream : file, default sys.stderr
    clock : callable, default time.monotonic
        Seconds; replaceable in tests.
    """

    def __init__(
        self,
        label: str = "t-SNE",
        *,
        n_frames: int | None = None,
        enabled: bool | None = None,
        stream: IO[str] | None = None,
        clock=time.monotonic,
    ):
        self.label = label
        self.n_frames = n_frames
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty()) if callable(isatty) else False
        self.enabled = enabled
        self.clock = clock
        self.created = clock()
        self.started: float | None = None  # when the optimisation started
        self.first_estimate: float | None = None  # from the first report's rate (iteration 10)
        self.estimate: float | None = None  # refined at the next report, from the rate since the first
        self._first: tuple[int, float] | None = None
        self.finished_after: float | None = None  # actual optimisation seconds
        self.done = 0
        self._bar: Any = None
        self._last_decile = 0

    def _say(self, text: str) -> None:
        if self._bar is not None:
            self._bar.write(f"{self.label}: {text}", file=self.stream)
        else:
            self.stream.write(f"{self.label}: {text}\n")
            self.stream.flush()

    def _open_bar(self, total: int) -> None:
        try:
            from tqdm import tqdm
        except ImportError:  # the bar is optional; lines every 10 % stand in for it
            return
        self._bar = tqdm(
            total=total, desc=f"{self.label}: t-SNE", unit="it", file=self.stream, dynamic_ncols=True, leave=True
        )

    def __call__(self, iteration: int, n_iterations: int) -> None:
        now = self.clock()
        if iteration == 0 or self.started is None:
            if self.started is not None:
                return
            self.started = now
            if self.enabled:
                frames = f"{self.n_frames} frames, " if self.n_frames is not None else ""
                self._say(
                    f"t-SNE on {frames}{n_iterations} iterations; optimisation starts after "
                    f"{now - self.created:.1f} s (reading, features, imports, PCA, affinities)"
                )
                self._open_bar(n_iterations)
            if iteration == 0:
                return
        step = iteration - self.done
        if step <= 0:
            return
        self.done = iteration
        if self._first is None and iteration < n_iterations:
            # The first iterations carry one-time costs (allocation, warm caches), so this is
            # a first guess, refined at the next report from the rate after them.
            self._first = (iteration, now)
            self.first_estimate = self.estimate = expected_seconds(iteration, now - self.started, n_iterations)
            if self.enabled:
                self._say(
                    f"expected {self.estimate:.0f} s for {n_iterations} iterations "
                    f"({(now - self.started) / iteration:.3g} s each over the first {iteration})"
                )
        elif self._first is not None and self.estimate is self.first_estimate and iteration < n_iterations:
            i0, t0 = self._first
            rate = (now - t0) / (iteration - i0)
            self.estimate = (t0 - self.started) + rate * (n_iterations - i0)
            if self.enabled:
                self._say(
                    f"expected {self.estimate:.0f} s for {n_iterations} iterations "
                    f"({rate:.3g} s each over iterations {i0}-{iteration})"
                )
        if iteration >= n_iterations:
            self.finished_after = now - self.started
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(step)
            if iteration >= n_iterations:
                self._bar.close()
                self._bar = None
        else:
            decile = int(10 * iteration / max(n_iterations, 1))
            if decile > self._last_decile or iteration >= n_iterations:
                self._last_decile = decile
                self._say(f"t-SNE iteration {iteration}/{n_iterations}, {now - self.started:.0f} s")
        if iteration >= n_iterations and self.estimate is not None:
            self._say(f"t-SNE done in {self.finished_after:.1f} s (expected {self.estimate:.0f} s)")
