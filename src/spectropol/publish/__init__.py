"""Layer 6: the self-contained release folder (``stage.build_release``)."""

from .stage import (
    CITATION,
    build_release,
    catalog,
    cmf_table,
    config_hash,
    copy_tree,
    export_published_layout,
    git_revision,
    provenance,
    release_readme,
    sha256_array,
    sha256_lazy,
    write_catalog,
    write_release_readme,
)

__all__ = [
    "CITATION",
    "build_release",
    "catalog",
    "cmf_table",
    "config_hash",
    "copy_tree",
    "export_published_layout",
    "git_revision",
    "provenance",
    "release_readme",
    "sha256_array",
    "sha256_lazy",
    "write_catalog",
    "write_release_readme",
]
