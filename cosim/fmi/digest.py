"""SHA-256 hex digests of the caches' keys, without loading OpenSSL for a few bytes.

``import hashlib`` loads OpenSSL's libcrypto: about 3 ms, 1.5 % of a one-FMU run's start-up, spent on
keys of a few hundred bytes.  CPython's own SHA-256 (the one hashlib falls back on without OpenSSL)
gives the same digests and loads in 0.2 ms, but hashes about 6 times slower: data of ``LARGE`` bytes
or more (an FMU archive, a huge description) goes to hashlib's.
"""
try:
    from _sha2 import sha256 as _builtin      # CPython >= 3.12
except ImportError:
    try:
        from _sha256 import sha256 as _builtin    # CPython 3.11
    except ImportError:          # another interpreter: hashlib's
        _builtin = None

LARGE = 1 << 20     # [bytes] about what CPython's SHA-256 hashes in the time OpenSSL takes to load


def sha256(data):
    """The hex SHA-256 of the bytes ``data``."""
    if _builtin is None or len(data) >= LARGE:
        import hashlib

        return hashlib.sha256(data).hexdigest()
    return _builtin(data).hexdigest()


def file_sha256(f):
    """The hex SHA-256 of the binary file ``f``, open and at its start (hashlib's: files are large)."""
    import hashlib

    return hashlib.file_digest(f, "sha256").hexdigest()
