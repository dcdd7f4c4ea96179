import type { Belief, VariableView } from "./types";

const GROUPS: { prefix: string; title: string }[] = [
  { prefix: "g_", title: "goals g" },
  { prefix: "u_", title: "user act u" },
  { prefix: "h_", title: "history h" },
  { prefix: "o_", title: "observed o" },
];

/** One bar per state of every g, u, h, o variable: the belief the wizard decides from. */
export function BeliefBars({ belief, variables }: { belief: Belief; variables: VariableView[] }) {
  return (
    <section class="belief" aria-label="Belief">
      {GROUPS.map((group) => {
        const vars = variables.filter((v) => v.name.startsWith(group.prefix));
        if (vars.length === 0) return null;
        return (
          <div class="belief-group" key={group.prefix}>
            <h3>{group.title}</h3>
            {vars.map((v) => (
              <div class="belief-var" key={v.name} data-variable={v.name}>
                <div class="belief-name">{v.name}</div>
                {v.states.map((state) => {
                  const p = belief[v.name]?.[state] ?? 0;
                  return (
                    <div
                      class="belief-bar"
                      key={state}
                      role="meter"
                      aria-label={`${v.name}=${state}`}
                      aria-valuemin={0}
                      aria-valuemax={1}
                      aria-valuenow={p}
                      data-state={state}
                      data-p={p.toFixed(4)}
                    >
                      <span class="belief-state">{state}</span>
                      <span class="belief-track">
                        <span class="belief-fill" style={{ width: `${(p * 100).toFixed(1)}%` }} />
                      </span>
                      <span class="belief-p">{(p * 100).toFixed(0)}%</span>
                    </div>
                  );
                })}
              </div>
            ))}
          </div>
        );
      })}
    </section>
  );
}
