"""The named corpus of plan libraries and loading by file suffix or name (above :mod:`parc.plan` and :mod:`parc.synth`).

>>> lib = load_library("teadomain")
>>> lib.goals
('TeaMaking', 'ChocoMaking', 'CoffeeMaking')
"""

from parc.corpus.load import (
    FORMATS,
    PARC_PR_SUFFIXES,
    YAML_SUFFIXES,
    LibraryFormat,
    format_for,
    load_library,
    register_format,
    save_library,
)
from parc.corpus.named import EXP2_NOISE, SHIPPED, example_description, list_examples, load_example

__all__ = [
    "EXP2_NOISE",
    "FORMATS",
    "PARC_PR_SUFFIXES",
    "SHIPPED",
    "YAML_SUFFIXES",
    "LibraryFormat",
    "example_description",
    "format_for",
    "list_examples",
    "load_example",
    "load_library",
    "register_format",
    "save_library",
]
