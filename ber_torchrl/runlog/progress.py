"""How far a run is: a tqdm bar at a terminal, else a plain line every few seconds.

A log file, a pipe, nohup, Slurm or a sweep's job cannot show a bar (it would be one
ever-growing line of carriage returns), so they get a line with the same figures instead.
"""

from __future__ import annotations

import logging
import sys
import time

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm


def _duration(seconds: float) -> str:
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


class Progress:
    """Epoch progress of one run; ``bar=None`` shows the bar when stderr is a terminal."""

    def __init__(
        self, total: int, initial: int, name: str, bar: bool | None, every_s: float
    ) -> None:
        self.total, self.epoch, self.name = total, initial, name
        self.bar = sys.stderr.isatty() if bar is None else bar
        self.every_s = every_s
        self._start_epoch, self._start = initial, time.monotonic()
        self._last_line = self._start
        self._tqdm = None
        if self.bar:
            # TorchRL's log lines go through tqdm's writer, above the bar instead of across it.
            self._redirect = logging_redirect_tqdm(loggers=[logging.getLogger("torchrl")])
            self._redirect.__enter__()
            self._tqdm = tqdm(total=total, initial=initial, desc=name, unit="epoch")

    def update(self, success: float) -> None:
        """One more epoch done, with the moving success it reached."""
        self.epoch += 1
        if self._tqdm is not None:
            self._tqdm.set_postfix(success=f"{success:.2f}")
            self._tqdm.update(1)
            return
        now = time.monotonic()
        if now - self._last_line >= self.every_s or self.epoch == self.total:
            self._last_line = now
            print(self.line(success, now - self._start), flush=True)

    def line(self, success: float, elapsed: float) -> str:
        """'<name>: epoch i/n (p %), r epochs/s, ETA t, success s'."""
        rate = (self.epoch - self._start_epoch) / max(elapsed, 1e-9)
        eta = _duration((self.total - self.epoch) / rate) if rate > 0 else "?"
        percent = 100 * self.epoch / self.total
        return (
            f"{self.name}: epoch {self.epoch}/{self.total} ({percent:.0f} %), "
            f"{rate:.3g} epochs/s, ETA {eta}, success {success:.2f}"
        )

    def close(self) -> None:
        if self._tqdm is not None:
            self._tqdm.close()
            self._redirect.__exit__(None, None, None)
