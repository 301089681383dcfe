"""The 1D CNN's architecture, as plain data (no torch: the run-time monitor loads it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from robots.errors import InvalidConfigError


@dataclass(frozen=True)
class CnnConfig:
    """Architecture. The paper used 8 filters."""

    features: int
    window: int = 10
    filters: int = 8
    kernel: int = 3
    hidden: int = 32
    outputs: int = 1

    def __post_init__(self) -> None:
        if self.window < self.kernel + 1:
            raise InvalidConfigError("window must exceed the kernel", "window")
        for name in ("features", "filters", "kernel", "hidden", "outputs"):
            if getattr(self, name) <= 0:
                raise InvalidConfigError(f"{name} must be positive", name)

    @property
    def pooled(self) -> int:
        return (self.window - self.kernel + 1) // 2

    def to_json(self) -> dict[str, int]:
        return asdict(self)
