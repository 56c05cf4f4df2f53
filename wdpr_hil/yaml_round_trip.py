"""A comment-preserving YAML round trip (``ruamel.yaml``) for the writers that change a
few values of a bundled file and keep everything else: its comments (one a field, the
project's rule), key order, quotes and layout."""

from ruamel.yaml import YAML
from ruamel.yaml.util import load_yaml_guess_indent


def round_trip_yaml(text):
    """A ruamel.yaml round-trip loader/dumper set up to reproduce ``text``'s layout:
    its block-sequence indentation (guessed by ruamel), its quotes, and no line
    wrapping (a row of a matrix stays on one line).  Booleans come out as
    ``true``/``false`` whatever their case was (ruamel does not keep it; the bundled
    files are lower case)."""
    _, indent, block_seq_indent = load_yaml_guess_indent(text)
    yaml = YAML()  # round trip: comments, key order and number formats are kept
    yaml.preserve_quotes = True
    yaml.width = 1 << 16
    if indent is not None:
        yaml.indent(mapping=indent, sequence=indent, offset=block_seq_indent or 0)
    return yaml
