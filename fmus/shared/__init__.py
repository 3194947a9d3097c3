"""Plain-Python model code shared by every FMU of this project.

The package is copied into each FMU when it is built, under a name unique to that FMU
(``<script>_lib``), so no FMU imports from the source tree at run time and two FMUs loaded
into one interpreter never share a module by accident.  Modules inside use relative imports only.
"""
