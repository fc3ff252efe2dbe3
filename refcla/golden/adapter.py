"""The adapter protocol: how the kit calls a foreign implementation, in Python or over a pipe.

An *adapter* is any Python object with one method per unit it implements. The kit
calls ``adapter.METHOD(**inputs)`` with the case's inputs (group parameters merged with
the test's own), decoded: arrays as NumPy arrays (float64, int64 or bool), scalars as
``int``/``float``/``bool``/``str``, nested lists and dicts as such. The method returns a
``dict`` whose keys include every key of the case's ``expected``; values may be NumPy
arrays, nested lists or scalars. A method that is missing, or that raises
``NotImplementedError`` (or :class:`Skip`), makes the case *skipped*; any other exception
fails the case with its message. An optional ``capabilities`` attribute (or method)
declares what the adapter does not do, so that those cases and outputs are *n/a*
(``refcla.golden.capabilities``).

``MODULE:OBJECT`` names an adapter: ``MODULE`` is imported, ``OBJECT`` is looked up in
it (dots allowed), and a class is instantiated without arguments.

For a non-Python implementation, ``--exec 'CMD'`` starts ``CMD`` (split like a shell
command line, run without a shell) and speaks JSON lines over its stdin and stdout, one
request per case and one response per request, in order::

    -> {"id": 7, "method": "sumtree", "inputs": {...}}
    <- {"id": 7, "outputs": {...}}        or  {"id": 7, "skip": "why"}
                                          or  {"id": 7, "error": "message"}

Before the first case the kit sends ``{"id": 0, "method": "capabilities", "inputs": {}}``
once; the ``outputs`` of the answer declare what the driver can do
(``refcla.golden.capabilities``), and a ``skip`` or ``error`` answer declares nothing.

Inputs are sent in the typed encoding of the case files (``refcla.golden.format``);
outputs may use it too, or plain JSON numbers and nested lists (a plain JSON number
that must match exactly should be written with 17 significant digits, or as an
``{"f64": hex}`` object). The kit closes stdin when it is done; the process should then
exit. Anything the process writes to stderr is passed through. Each response must come
within ``--timeout`` seconds (default 60); after the first timeout, crash or lost step the
command is stopped and the remaining cases are reported as not run.

:data:`METHODS` lists every method with its unit, its inputs and its outputs;
``docs/cross-check.md`` ("Method reference") defines each input and output.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import queue
import shlex
import signal
import subprocess
import threading
import time
from typing import Any

from refcla.golden.format import decode, encode

__all__ = [
    "METHODS",
    "NESTED_OUTPUTS",
    "CAPABILITIES_METHOD",
    "Skip",
    "AdapterError",
    "Client",
    "PythonClient",
    "ExecClient",
    "DriverStopped",
    "DEFAULT_TIMEOUT",
    "exit_description",
    "load_adapter",
    "open_client",
]

#: method -> (unit, inputs, outputs). Inputs in brackets are optional.
METHODS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "sumtree": (
        "sumtree",
        ("capacity", "set_indices", "set_values", "queries", "swap_a", "swap_b"),
        ("leaves", "total", "indices", "min", "argmin"),
    ),
    "stratified_sample": (
        "sampling",
        ("capacity", "alpha", "epsilon", "td_errors", "uniforms", "beta", "weight_norm"),
        ("priorities", "indices", "probabilities", "weights"),
    ),
    "sample_indices": (
        "sampling",
        (
            "capacity",
            "alpha",
            "epsilon",
            "td_errors",
            "beta",
            "weight_norm",
            "batch_size",
            "n_batches",
            "seed",
        ),
        ("indices", "weights"),
    ),
    "beta_schedule": ("beta", ("start", "increment", "end", "n_batches"), ("beta",)),
    "replay_writes": (
        "replacement",
        ("capacity", "alpha", "epsilon", "replacement", "ops"),
        ("addresses", "priorities", "max_priority", "write_pointer"),
    ),
    "replay_stream": (
        "stream",
        (
            "scheme",
            "capacity",
            "alpha",
            "epsilon",
            "weight_norm",
            "beta_start",
            "beta_increment",
            "beta_end",
            "learn_start",
            "uniforms",
            "td_errors",
            "n_segments",
            "C",
            "phi",
            "frozen_fraction",
            "segment_td_abs",
        ),
        (
            "write_addresses",
            "beta",
            "indices",
            "weights",
            "priorities",
            "segmented_at",
            "lower_bounds",
            "lengths",
            "lists",
            "swaps",
            "s_ptr",
            "contents",
        ),
    ),
    "segment_table": ("segment_table", ("n", "n_segments", "C"), ("F", "rank_segment", "sizes")),
    "segment": (
        "segmentation",
        ("td_abs", "kappa", "phi", "n_segments", "C"),
        ("n_fresh", "lower_bounds", "lengths", "lists", "segment_of"),
    ),
    "classification_swap": (
        "classification_swap",
        (
            "capacity",
            "frozen_fraction",
            "lower_bounds",
            "lengths",
            "lists",
            "s_ptr",
            "contents",
            "steps",
        ),
        ("frozen_length", "steps"),
    ),
    "lifetimes": (
        "lifetimes",
        ("capacity", "ops"),
        ("lifetimes", "births", "overwrite_steps", "swap_counts", "birth", "swaps"),
    ),
    "memory": (
        "memory",
        ("task", "scheme", "capacity", "n_segments", "phi"),
        (
            "record_words",
            "pointer_words",
            "list_words",
            "boundary_words",
            "extra_words",
            "total_words",
            "total_bytes",
            "total_kb",
            "equal_memory_capacity",
            "memory_transitions",
            "inferences",
            "sorted_elements",
        ),
    ),
    "mlp": (
        "networks",
        ("weights", "biases", "activations", "side_dim", "side_layer", "x", "side", "grad_out"),
        ("y", "grad_x", "grad_side", "grad_weights", "grad_biases"),
    ),
    "optimizer_step": (
        "optimizers",
        ("kind", "lr", "beta1", "beta2", "eps", "weight_decay", "decay_mask", "params", "grads"),
        ("params", "m", "second"),
    ),
    "ou_noise": ("noise", ("theta", "sigma", "dt", "mu", "normals"), ("x",)),
    "ddpg_update": (
        "ddpg",
        ("config", "params", "batch", "is_weights"),
        ("td_errors", "actor", "critic", "actor_target", "critic_target"),
    ),
    "env_rollout": (
        "envs",
        ("task", "qpos_draws", "qvel_draws", "actions"),
        ("initial_observation", "observations", "rewards", "discounts", "n_steps"),
    ),
    "end_to_end": (
        "end_to_end",
        ("config", "histogram_edges"),
        ("episode_returns", "episode_lengths", "updates", "lifetime_histogram", "weights_sha256"),
    ),
}


#: method -> output -> the keys of each item of that output (a list of objects, one per
#: step). Each such key is an output of its own in the report: ``steps.swaps``.
NESTED_OUTPUTS: dict[str, dict[str, tuple[str, ...]]] = {
    "classification_swap": {
        "steps": (
            "contents_before",
            "classes",
            "skips",
            "acted_at",
            "outcomes",
            "swaps",
            "s_ptr",
            "contents_after",
        )
    },
}

#: The ``--exec`` request sent once before the first case (``"inputs": {}``); the
#: answer's ``outputs`` is the capability declaration (``refcla.golden.capabilities``).
CAPABILITIES_METHOD = "capabilities"


class Skip(Exception):  # noqa: N818 - it is a signal, not an error
    """Raise from an adapter method to report the case as skipped (with a reason)."""


class AdapterError(RuntimeError):
    """The adapter could not be loaded or broke the protocol."""


class Client:
    """What the runner talks to: ``call(method, inputs) -> outputs``; raises :class:`Skip`."""

    name = "adapter"

    def call(self, method: str, inputs: dict) -> dict:  # pragma: no cover - interface
        """Run one case; return its outputs or raise :class:`Skip`."""
        raise NotImplementedError

    def capabilities(self) -> Any:
        """The adapter's :class:`~refcla.golden.capabilities.Capabilities` (default: full)."""
        from refcla.golden.capabilities import FULL

        return FULL

    def close(self) -> None:
        """Release resources (end a subprocess)."""

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PythonClient(Client):
    """Calls methods of a Python adapter object."""

    def __init__(self, adapter: Any, name: str | None = None) -> None:
        self.adapter = adapter
        self.name = name or type(adapter).__name__
        self._caps: Any = None

    def capabilities(self) -> Any:
        """The adapter's ``capabilities`` attribute (or method), validated once."""
        from refcla.golden.capabilities import parse_capabilities

        if self._caps is None:
            doc = getattr(self.adapter, "capabilities", None)
            if callable(doc):
                doc = doc()
            self._caps = parse_capabilities(doc, f"{self.name}: capabilities")
        return self._caps

    def call(self, method: str, inputs: dict) -> dict:
        """Call ``adapter.method(**inputs)``; missing or ``NotImplementedError`` skips."""
        fn = getattr(self.adapter, method, None)
        if fn is None or not callable(fn):
            raise Skip(f"{self.name} has no method {method}")
        try:
            out = fn(**inputs)
        except NotImplementedError as exc:
            raise Skip(str(exc) or f"{method} not implemented") from exc
        if out is NotImplemented:
            raise Skip(f"{method} returned NotImplemented")
        if not isinstance(out, dict):
            raise AdapterError(f"{method} must return a dict, got {type(out).__name__}")
        return out


#: Seconds an ``--exec`` command has to answer one request (``--timeout``).
DEFAULT_TIMEOUT = 60.0


class DriverStopped(AdapterError):
    """The ``--exec`` command is gone: it timed out (and was killed), crashed or lost step.

    ``cause`` is the short reason the runner gives the cases that are then not run, such
    as ``"driver timed out"`` or ``"driver exited with code 3"``.
    """

    def __init__(self, message: str, cause: str) -> None:
        super().__init__(message)
        self.cause = cause


def _check_timeout(timeout: Any) -> float:
    if isinstance(timeout, bool) or not isinstance(timeout, int | float):
        raise TypeError(f"timeout must be a number of seconds, got {type(timeout).__name__}")
    if not math.isfinite(timeout) or timeout <= 0:
        raise ValueError(f"timeout must be a finite number of seconds > 0, got {timeout!r}")
    return float(timeout)


def exit_description(returncode: int) -> str:
    """``"driver exited with code 3"`` or ``"driver killed by signal 9 (SIGKILL)"``."""
    if returncode >= 0:
        return f"driver exited with code {returncode}"
    try:
        name = f" ({signal.Signals(-returncode).name})"
    except ValueError:
        name = ""
    return f"driver killed by signal {-returncode}{name}"


class ExecClient(Client):
    """Runs a command and exchanges one JSON line per case over its stdin/stdout.

    Each request has ``timeout`` seconds for its response. After a timeout the command
    is killed (its whole process group) and every later call fails at once with
    :class:`DriverStopped`, so a hung driver costs one timeout, not one per case, and a
    late reply can never be taken for the next case's. A response whose ``id`` is older
    than the request's is a stale duplicate and is discarded; a newer or missing ``id``
    means the driver lost step and stops it too. A crash is reported with the real exit
    code or signal (decision GK1).
    """

    def __init__(self, command: str, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.timeout = _check_timeout(timeout)
        argv = shlex.split(command)
        if not argv:
            raise AdapterError("--exec needs a command")
        self.name = command
        try:
            self.proc = subprocess.Popen(
                argv,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
                encoding="utf-8",
                bufsize=1,
                start_new_session=os.name == "posix",
            )
        except OSError as exc:
            raise AdapterError(f"cannot start {command!r}: {exc.strerror or exc}") from None
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._next_id = 1
        self._stopped: str | None = None
        self._caps: Any = None
        #: Set when the capabilities request failed (the report shows it as a note).
        self.capabilities_note = ""

    def _read(self) -> None:
        assert self.proc.stdout is not None
        try:
            for line in self.proc.stdout:
                self._lines.put(line)
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            self._lines.put(f"\x00{type(exc).__name__}: {exc}")
        self._lines.put(None)

    def _kill(self) -> None:
        """Kill the command and everything it started, and reap it."""
        if self.proc.poll() is None:
            try:
                if os.name == "posix":
                    os.killpg(self.proc.pid, signal.SIGKILL)
                else:  # pragma: no cover - no process groups
                    self.proc.kill()
            except (ProcessLookupError, PermissionError):
                pass
        self.proc.wait()

    def _exit_cause(self) -> str:
        """Wait for a command whose output ended and describe how it ended."""
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._kill()
            return "driver closed its output"
        return exit_description(code)

    def _stop(self, message: str, cause: str) -> DriverStopped:
        self._stopped = cause
        return DriverStopped(f"{self.name!r}: {message}", cause)

    def call(self, method: str, inputs: dict) -> dict:
        """Send one request line and wait for its response line (at most ``timeout`` s)."""
        if self._stopped is not None:
            raise DriverStopped(f"{self.name!r}: {self._stopped} earlier in the run", self._stopped)
        rid = self._next_id
        self._next_id += 1
        request = {"id": rid, "method": method, "inputs": encode(inputs)}
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(json.dumps(request, separators=(",", ":")) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            cause = self._exit_cause()
            raise self._stop(f"{cause} before reading request {rid}", cause) from None
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                line = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                self._kill()
                raise self._stop(
                    f"no response in {self.timeout:g} s to request {rid} ({method}); "
                    "driver stopped (killed)",
                    "driver timed out",
                ) from None
            if line is None:
                cause = self._exit_cause()
                raise self._stop(f"{cause} with request {rid} ({method}) unanswered", cause)
            if line.startswith("\x00"):
                self._kill()
                raise self._stop(f"unreadable output: {line[1:].strip()}", "driver output broken")
            if not line.strip():
                continue
            try:
                response = json.loads(line)
            except json.JSONDecodeError:
                raise AdapterError(
                    f"{self.name!r} sent a line that is not JSON: {line[:80]!r}"
                ) from None
            got = response.get("id") if isinstance(response, dict) else None
            if isinstance(got, int) and not isinstance(got, bool) and 0 <= got < rid:
                continue  # a stale duplicate of an answered (or abandoned) request
            if got != rid or isinstance(got, bool):
                self._kill()
                raise self._stop(
                    f"response id {got!r}, expected {rid}; driver stopped (out of step)",
                    "driver out of step",
                )
            break
        if "skip" in response:
            raise Skip(str(response["skip"]))
        if "error" in response:
            raise AdapterError(str(response["error"]))
        outputs = response.get("outputs")
        if not isinstance(outputs, dict):
            raise AdapterError(f"{self.name!r}: response {rid} has no 'outputs' object")
        return decode(outputs)

    def capabilities(self) -> Any:
        """Ask the command once (``{"method": "capabilities"}``) and validate the answer.

        A ``skip`` or ``error`` answer declares nothing (refcla's full contract), so a
        driver that predates the request keeps working. A driver that stops here raises
        :class:`DriverStopped` like any case would.
        """
        from refcla.golden.capabilities import FULL, parse_capabilities

        if self._caps is None:
            if self._next_id == 1:
                self._next_id = 0  # the capabilities request is id 0; cases count from 1
            try:
                doc = self.call(CAPABILITIES_METHOD, {})
            except Skip:
                self._caps = FULL
            except DriverStopped:
                raise
            except AdapterError as exc:
                self.capabilities_note = (
                    f"the capabilities request failed ({exc}); refcla's full contract assumed"
                )
                self._caps = FULL
            else:
                self._caps = parse_capabilities(doc, f"{self.name!r}: capabilities")
        return self._caps

    def close(self) -> None:
        """Close stdin and wait for the process (killed after 10 s); close the pipes."""
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._kill()
        self._reader.join(timeout=5)
        if self.proc.stdout is not None and not self._reader.is_alive():
            self.proc.stdout.close()


def load_adapter(spec: str) -> Any:
    """Import ``MODULE:OBJECT`` and return the adapter (a class is instantiated)."""
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise AdapterError(f"adapter must be MODULE:OBJECT, got {spec!r}")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise AdapterError(f"cannot import {module_name!r}: {exc}") from exc
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError as exc:
            raise AdapterError(f"{module_name!r} has no attribute {attr!r}") from exc
    if isinstance(obj, type):
        obj = obj()
    return obj


def open_client(
    adapter: str | None = None, exec_cmd: str | None = None, timeout: float | None = None
) -> Client:
    """A client for ``--adapter MODULE:OBJECT`` or ``--exec 'CMD'`` (exactly one).

    ``timeout`` (seconds per response, default :data:`DEFAULT_TIMEOUT`) applies to
    ``--exec`` only; giving it with ``--adapter`` is a ``ValueError``.
    """
    if (adapter is None) == (exec_cmd is None):
        raise AdapterError("give exactly one of --adapter MODULE:OBJECT and --exec 'CMD'")
    if adapter is not None:
        if timeout is not None:
            raise ValueError("--timeout applies to --exec only, not to --adapter")
        return PythonClient(load_adapter(adapter), name=adapter)
    return ExecClient(exec_cmd, DEFAULT_TIMEOUT if timeout is None else timeout)  # type: ignore[arg-type]
