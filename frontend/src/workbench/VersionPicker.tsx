import type { ModelVersion } from "./reviewApi";
import { newestFirst, versionOption } from "./versions";

/** A model version by id, from the service's list (GET /api/v1/models), the active one marked. */
export function VersionPicker({
  versions,
  value,
  onChange,
  any,
  testId,
}: {
  versions: readonly ModelVersion[];
  value: string;
  onChange: (value: string) => void;
  /** The option for "no version chosen" (e.g. "any"); none when a version must be chosen. */
  any?: string;
  testId?: string;
}) {
  const known = versions.some((v) => String(v.id) === value);
  return (
    <select value={value} data-testid={testId} onChange={(e) => onChange((e.currentTarget as HTMLSelectElement).value)}>
      {any !== undefined && <option value="">{any}</option>}
      {/* A version named by the URL that the list does not (yet) hold stays selectable. */}
      {value && !known && <option value={value}>v{value}</option>}
      {newestFirst(versions).map((v) => (
        <option key={v.id} value={String(v.id)} data-active={v.active ? "" : undefined}>
          {versionOption(v)}
        </option>
      ))}
    </select>
  );
}
