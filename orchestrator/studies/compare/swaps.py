"""Plant and controller swapped in a scenario (fixed ports make them exchangeable)."""

from __future__ import annotations

import re

from components import REGISTRY


def swap_scenario(text: str, fmus: dict[str, str], fmu_prefix: str = "../fmus/") -> str:
    """The scenario ``text`` with component ``role``'s ``fmu = ...`` line pointing at
    ``fmus[role]`` (an FMU model name of ours), and every FMU path under ``fmu_prefix``.

    Parameters in the file that the new component does not declare (the ZNN-only
    ``activation``, ``p``, ``xi`` for another controller) are dropped, with a comment
    saying so; nothing else changes.
    """
    out, table = [], None
    for line in text.splitlines():
        header = re.match(r"\s*\[([^\]]+)\]", line)
        if header:
            table = header.group(1).strip()
        m = re.match(r'(\s*fmu\s*=\s*)"\.\./fmus/([^"]+)\.fmu"(.*)$', line)
        role = table.removeprefix("components.") if table else None
        if m:
            name = fmus.get(role, m.group(2)) if role else m.group(2)
            out.append(f'{m.group(1)}"{fmu_prefix}{name}.fmu"{m.group(3)}')
            continue
        if role and role.endswith(".parameters") and role.split(".")[0] in fmus:
            key = re.match(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*=", line)
            cls = REGISTRY[fmus[role.split(".")[0]]]
            if key and key.group(1) not in {p.name for p in cls.ports}:
                out.append(f"# dropped: {line.strip()}  (not a parameter of {cls.fmu_name})")
                continue
        out.append(line)
    return "\n".join(out) + "\n"
