"""Write a copy of a bus file with other watchdogs, in seconds, everything else kept.

``wdpr-hil check-host --write-bus B OUT`` writes the watchdogs it recommends for this
host this way; tests and benchmarks that run at another period than the rig's write a
bus with watchdogs scaled to theirs.  The file goes through a comment-preserving YAML
round trip (:func:`wdpr_hil.yaml_round_trip.round_trip_yaml`): comments, key order and
layout stay as they were.
"""

from pathlib import Path

from wdpr_hil.config.bus import WATCHDOG_FIELDS, load_bus
from wdpr_hil.files import atomic_writer
from wdpr_hil.yaml_round_trip import round_trip_yaml

# The fields of a bus file that name a file relative to it.
_RELATIVE_FILE_FIELDS = ("dbc", "eds")


def write_bus_with_watchdogs(source, out_path, command_timeout_s, feedback_timeout_s,
                             note=None):
    """Write a copy of bus file ``source`` with both watchdogs given in seconds.

    A watchdog the file gives in control periods (``*_timeout_periods``, files written
    before seconds) is replaced by its field in seconds, at the same place and with its
    comment.  The DBC or EDS the file names stays found: written elsewhere than beside
    ``source``, the copy names it by its absolute path.  The copy is checked by loading
    it (:func:`wdpr_hil.config.bus.load_bus`) before it replaces ``out_path``.

    Parameters
    ----------
    source : str or os.PathLike
        The bus file to copy.
    out_path : str or os.PathLike
        Where to write (may equal ``source``).
    command_timeout_s : float
        The drives' command (cia402: SYNC and RPDO) watchdog, s.
    feedback_timeout_s : float
        The harness's feedback watchdog, s.
    note : str, optional
        A comment line put above each watchdog (why it has this value).

    Returns
    -------
    wdpr_hil.config.bus.Bus
        The bus written, loaded back.
    """
    source, out_path = Path(source), Path(out_path)
    text = source.read_text()
    yaml = round_trip_yaml(text)
    data = yaml.load(text)
    new = {"command": float(command_timeout_s), "feedback": float(feedback_timeout_s)}
    for kind, (seconds_field, periods_field) in WATCHDOG_FIELDS.items():
        if periods_field in data:
            keys = list(data)
            position = keys.index(periods_field)
            comment = data.ca.items.get(periods_field)
            del data[periods_field]
            data.insert(position, seconds_field, new[kind])
            if comment is not None:
                data.ca.items[seconds_field] = comment
        else:
            data[seconds_field] = new[kind]
        if note:
            data.yaml_set_comment_before_after_key(seconds_field, before=note)
    if out_path.resolve().parent != source.resolve().parent:
        for field in _RELATIVE_FILE_FIELDS:
            if data.get(field):
                data[field] = str((source.parent / data[field]).resolve())
    with atomic_writer(out_path, "w") as f:
        yaml.dump(data, f)
        f.flush()
        load_bus(f.name)  # refuse to replace out_path with a file that does not load
    return load_bus(out_path)
