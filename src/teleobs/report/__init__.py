"""Reproducing the paper (`reproduce`: its figures, its claims, a report) and the figures of one
run (`runplot`, `animate`). Nothing is imported here, so that a light module of the package
(`rundir`, for the command line) does not load matplotlib and the study."""
