"""A progress display on stderr for long runs: tqdm when installed, else one line per finished item."""

from __future__ import annotations

import sys
import time
from typing import Any


class Progress:
    """``with Progress(total, "evaluate") as p: p.update("LiftEgg seed 0: success")``."""

    def __init__(self, total: int, desc: str, *, enabled: bool = True, unit: str = "episode") -> None:
        self.total, self.desc, self.enabled, self.unit = total, desc, enabled, unit
        self.count = 0
        self._bar: Any = None
        self._t0 = time.perf_counter()

    def __enter__(self) -> Progress:
        if self.enabled:
            try:
                from tqdm import tqdm

                self._bar = tqdm(total=self.total, desc=self.desc, unit=self.unit, file=sys.stderr, dynamic_ncols=True)
            except ImportError:
                print(f"{self.desc}: {self.total} {self.unit}s", file=sys.stderr, flush=True)
        return self

    def update(self, message: str = "", n: int = 1) -> None:
        self.count += n
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
            if message:
                self._bar.set_postfix_str(message, refresh=True)
        else:
            elapsed = time.perf_counter() - self._t0
            print(f"  [{self.count}/{self.total}] {elapsed:6.0f} s  {message}", file=sys.stderr, flush=True)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.close()
