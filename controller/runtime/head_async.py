"""asyncio for `Head`: the blocking call in a worker thread, the event loop free meanwhile.

    async with ...:
        result = await head.move_to_async(pan_deg=30, tilt_deg=10)

Each call runs on its own `StopToken`; cancelling the awaiting task stops the head (it decelerates
within its limits, the exit policy is applied as for any stop) and the task then ends cancelled,
once the head is at rest: the braking happens in the worker thread while the event loop goes on.
`AsyncCalls` gives a head class (the local `Head`, the network's `RemoteHead`) its *_async methods.
"""
from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, Callable

from .stop_token import StopToken

if TYPE_CHECKING:
    from .control_loop import RunResult


async def call_stoppable(call: Callable[..., Any], /, *args, **kwargs) -> Any:
    """`call(*args, stop=token, **kwargs)` in the loop's default executor; cancellation -> `token.stop()`."""
    import asyncio  # here, not at the top: a head that is never awaited (a dry run) does not load it

    token = kwargs.pop("stop", None) or StopToken()
    future = asyncio.get_running_loop().run_in_executor(None, functools.partial(call, *args, stop=token, **kwargs))
    try:
        return await asyncio.shield(future)
    except asyncio.CancelledError:
        token.stop()
        try:
            await future   # braking: the event loop keeps running
        except Exception:  # noqa: BLE001 - MotionInterrupted is the expected end; cancelled is what we report
            pass
        raise


class AsyncCalls:
    """`move_to_async`, `look_at_async`, `home_async` and `run_async` for a class whose blocking
    `move_to`, `home` and `run` take `stop=` (a `StopToken`): `Head` and `RemoteHead` alike."""

    move_to: Callable[..., RunResult]
    home: Callable[..., RunResult]
    run: Callable[..., RunResult]

    async def move_to_async(self, *args, **kwargs) -> RunResult:
        """`move_to` in a worker thread; cancelling the task stops the head within its limits."""
        return await call_stoppable(self.move_to, *args, **kwargs)

    async def look_at_async(self, x: float, y: float, z: float, **motion) -> RunResult:
        """`look_at` in a worker thread (as `move_to_async`)."""
        return await self.move_to_async(look_at=(x, y, z), **motion)

    async def home_async(self, *args, **kwargs) -> RunResult:
        """`home` in a worker thread (as `move_to_async`)."""
        return await call_stoppable(self.home, *args, **kwargs)

    async def run_async(self, *args, **kwargs) -> RunResult:
        """`run` in a worker thread (as `move_to_async`)."""
        return await call_stoppable(self.run, *args, **kwargs)
