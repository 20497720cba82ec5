"""Every mutant of `mutants.py`: the kernels' and the tools' lists, in that order."""

from mutant_list_kernels import MUTANTS as KERNELS
from mutant_list_tools import MUTANTS as TOOLS

MUTANTS = [*KERNELS, *TOOLS]
