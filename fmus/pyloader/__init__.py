"""fmus/pyloader: the C front of pythonfmu's and pythonfmu3's Linux binaries (docs/interop.md)."""
