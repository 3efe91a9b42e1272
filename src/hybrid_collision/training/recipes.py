"""Named training recipes, kept as data (``recipes.toml`` beside this module).

A recipe is a named table of an approximator's own options. ``recipe = "NAME"`` among a pair's
approximator options (a config, :func:`~hybrid_collision.learning.train_pair`, ``train --recipe``)
stands for them; the options written beside it win key by key. Resolved once, by
:func:`apply_recipe`, before the approximator is made.
"""

from __future__ import annotations

import copy
import difflib
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

from hybrid_collision.errors import ConfigError

RECIPES_FILE = "recipes.toml"


@dataclass(frozen=True)
class Recipe:
    """A named set of options for one approximator method."""

    name: str
    method: str
    description: str
    options: dict = field(default_factory=dict)


def _parse(data: dict, where: str) -> dict[str, Recipe]:
    raw: dict[str, dict] = {}
    for name, table in data.items():
        if not isinstance(table, dict) or set(table) - {"method", "description", "options", "base"}:
            raise ConfigError(f"{where}: recipe {name!r} must be a table of method, description, options and "
                              f"an optional base, got {table!r}")
        raw[name] = table

    def resolve(name: str, seen: tuple[str, ...]) -> Recipe:
        table = raw[name]
        base = table.get("base")
        options = dict(table.get("options", {}))
        if base is not None:
            if base not in raw or base in seen:
                raise ConfigError(f"{where}: recipe {name!r} has base {base!r}, which is "
                                  + ("a cycle" if base in seen else "not a recipe"))
            parent = resolve(base, seen + (name,))
            if parent.method != table.get("method"):
                raise ConfigError(f"{where}: recipe {name!r} ({table.get('method')}) is based on {base!r} "
                                  f"({parent.method})")
            options = {**parent.options, **options}
        return Recipe(name, str(table.get("method")), " ".join(str(table.get("description", "")).split()), options)

    return {name: resolve(name, ()) for name in raw}


@lru_cache(maxsize=1)
def recipes() -> dict[str, Recipe]:
    """Every named recipe (``recipes.toml``), by name. Plain data, cheap to read (the command line's
    help lists them); that each option is one of its method's parameters is checked by the tests,
    and again when the approximator is made."""
    text = (resources.files("hybrid_collision.training") / RECIPES_FILE).read_text(encoding="utf-8")
    return _parse(tomllib.loads(text), RECIPES_FILE)


def get_recipe(name, method: str | None = None, where: str = "recipe") -> Recipe:
    """The recipe ``name`` (for ``method``, if given); an unknown name is a ConfigError listing them."""
    known = recipes()
    if not isinstance(name, str) or name not in known:
        close = difflib.get_close_matches(str(name), known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"{where}: unknown recipe {name!r}{hint}; the recipes are {', '.join(known)} "
                          "(hybrid-collision train --help describes them)")
    recipe = known[name]
    if method is not None and recipe.method != method:
        raise ConfigError(f"{where}: recipe {name!r} is for method {recipe.method!r}, not {method!r}")
    return recipe


def apply_recipe(method: str, options: dict | None, where: str = "approximator options") -> dict:
    """``options`` with its ``recipe`` replaced by the recipe's options (those given win)."""
    opts = dict(options or {})
    if "recipe" not in opts:
        return opts
    recipe = get_recipe(opts.pop("recipe"), method, f"{where}.recipe")
    return {**copy.deepcopy(recipe.options), **opts}
