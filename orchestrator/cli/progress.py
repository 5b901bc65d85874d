"""What a running command tells the user: one line when the time loop starts (scripts and tests
wait for it), and a tqdm bar on a terminal for runs that last more than a couple of seconds."""

from __future__ import annotations

import sys

BAR_DELAY = 2.0  # seconds before a bar appears: short runs print none


class RunProgress:
    def __init__(self, label: str):
        self.label = label
        self.bar = None

    def start(self, n_steps: int) -> None:
        print(f"running {self.label}: {n_steps} steps", file=sys.stderr, flush=True)
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=n_steps, unit="step", delay=BAR_DELAY, file=sys.stderr, dynamic_ncols=True,
                            leave=False)

    def __call__(self, steps_done: int) -> None:
        if self.bar is not None:
            self.bar.update(steps_done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
