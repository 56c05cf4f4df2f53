"""SignalLogger: every logged signal of a Diagram through one Multiplexer and one sink.

Nineteen ``VectorLogSink``s cost about 2 us a period each; one C++ ``Multiplexer`` in
front of one sink costs about as much as one sink.  The logger keeps the layout of the
muxed vector (signal name -> columns), so a run reads its signals back by name, and it
can hand over what it holds and forget it (:meth:`SignalLogger.take`), so a run that
writes its log as it goes keeps a bounded amount in memory.
"""

import dataclasses

import numpy as np
from pydrake.systems.primitives import Multiplexer, VectorLogSink


@dataclasses.dataclass
class SignalLogger:
    """The one sink of a Diagram's logged signals and where each signal sits in it.

    Attributes
    ----------
    sink : pydrake.systems.primitives.VectorLogSink
        Samples the muxed signals once per period (a periodic publish event).
    layout : dict of str to slice
        Signal group name -> its columns in the muxed vector, in the order added.
    """

    sink: object
    layout: dict

    @property
    def names(self):
        """The logged signal group names, in mux order."""
        return list(self.layout)

    def read(self, context):
        """What the sink holds: (times (n,) s, {name: (n, k) array})."""
        log = self.sink.FindLog(context)
        return self._split(log)

    def take(self, context):
        """Like :meth:`read`, then clear the sink's log (it keeps its capacity)."""
        times, data = self.take_raw(context)
        return times, self.split(data)

    def take_raw(self, context):
        """(times (n,) s, data (n, width)) the sink holds, muxed; then clear its log."""
        log = self.sink.FindMutableLog(context)
        times, data = np.array(log.sample_times()), np.array(log.data()).T
        log.Clear()
        return times, data

    def split(self, data):
        """{name: (n, k) array} of muxed samples ``data`` (n, width)."""
        return {name: data[:, columns].copy() for name, columns in self.layout.items()}

    def _split(self, log):
        return np.array(log.sample_times()), self.split(np.array(log.data()).T)


def add_signal_logger(builder, ports, period_s, name="signal_log"):
    """Mux every output port of ``ports`` (name -> OutputPort) into one VectorLogSink.

    Parameters
    ----------
    builder : pydrake.systems.framework.DiagramBuilder
    ports : dict of str to pydrake.systems.framework.OutputPort
        The signals to log, by group name; all ports must belong to ``builder``'s systems.
    period_s : float
        Sampling period, s (the control period: one sample per period).
    name : str
        Name of the sink; the Multiplexer is ``<name>_mux``.

    Returns
    -------
    SignalLogger
    """
    sizes = [port.size() for port in ports.values()]
    mux = builder.AddNamedSystem(f"{name}_mux", Multiplexer(sizes))
    sink = builder.AddNamedSystem(name, VectorLogSink(sum(sizes), period_s))
    layout, start = {}, 0
    for i, (signal, port) in enumerate(ports.items()):
        builder.Connect(port, mux.GetInputPort(f"u{i}"))   # Drake's mux inputs: u0, u1, ...
        layout[signal] = slice(start, start + sizes[i])
        start += sizes[i]
    builder.Connect(mux.GetOutputPort("y0"), sink.GetInputPort("data"))
    return SignalLogger(sink=sink, layout=layout)
