"""Config sections that dump as they were written, so the stages' cache keys stay those of the YAML."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from pydantic import (
    BaseModel,
    PrivateAttr,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidatorFunctionWrapHandler,
    model_serializer,
    model_validator,
)
from pydantic_core import to_jsonable_python


class WrittenSection(BaseModel):
    """A config section whose dump is what was written: the fields given, in the form given.

    The stages' cache keys hash config dumps (`ExperimentConfig.section_dump`). `allocation:` and
    `learning.negative_options` were free mappings before they had a schema, and their dump was the
    mapping as written; a section of this class dumps the same, so existing experiments stay cached:
    defaults stay out of the dump, and a value keeps the form it was written in (``area_m: 30``
    dumps as 30, not 30.0). A dump validated again (``--set``, a deployment's parameters, a worker
    process) gives the same section and the same dump. A field changed after validation
    (``model_copy(update=...)``, assignment) dumps its new value.

    Examples
    --------
    >>> class Box(WrittenSection):
    ...     side_m: float = 1.0
    ...     colour: str = "red"
    >>> box = Box.model_validate({"side_m": 30})
    >>> box.side_m, box.model_dump(), box.model_dump_json()
    (30.0, {'side_m': 30}, '{"side_m":30}')
    >>> box.model_copy(update={"colour": "blue"}).model_dump()
    {'side_m': 30, 'colour': 'blue'}
    >>> Box().model_dump()
    {}
    """

    _written: dict[str, Any] = PrivateAttr(default_factory=dict)  # field -> the value as given
    _validated: dict[str, Any] = PrivateAttr(default_factory=dict)  # field -> what it became

    @model_validator(mode="wrap")
    @classmethod
    def _remember_written(cls, data: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        """Keep the given mapping beside the validated section (an instance passes through as is)."""
        section = handler(data)
        if isinstance(data, Mapping) and isinstance(section, WrittenSection) and section is not data:
            written = {name: copy.deepcopy(value) for name, value in data.items()}
            section._written = written
            section._validated = {name: copy.deepcopy(getattr(section, name)) for name in written}
        return section

    @model_serializer(mode="wrap")
    def _dump_as_written(self, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> Any:
        """The fields set, each as written unless it changed since validation."""
        full = handler(self)
        later = [name for name in type(self).model_fields if name in self.model_fields_set]
        out: dict[str, Any] = {}
        for name in [*self._written, *(n for n in later if n not in self._written)]:
            if name not in full:  # left out by the caller (exclude=...)
                continue
            if name in self._written and getattr(self, name) == self._validated[name]:
                value = self._written[name]
                out[name] = to_jsonable_python(value) if info.mode_is_json() else copy.deepcopy(value)
            else:
                out[name] = full[name]
        return out
