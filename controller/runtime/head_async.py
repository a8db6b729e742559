"""asyncio for `Head`: the blocking call in a worker thread, the event loop free meanwhile.

    async with ...:
        result = await head.move_to_async(pan_deg=30, tilt_deg=10)

Each call runs on its own `StopToken`; cancelling the awaiting task stops the head (it decelerates
within its limits, the exit policy is applied as for any stop) and the task then ends cancelled,
once the head is at rest: the braking happens in the worker thread while the event loop goes on.
"""
from __future__ import annotations

import asyncio
import functools
from typing import Any, Callable

from .stop_token import StopToken


async def call_stoppable(call: Callable[..., Any], /, *args, **kwargs) -> Any:
    """`call(*args, stop=token, **kwargs)` in the loop's default executor; cancellation -> `token.stop()`."""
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
