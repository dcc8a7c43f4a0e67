//! An agent's task: the formula (inline or `task_file`), parsed, translated, and its propositions
//! checked against the world's regions and the agent's actions.

use super::*;

impl Validator<'_> {
    pub(super) fn task(
        &mut self,
        a: &RawAgent,
        world: Option<&World>,
        actions: &[Action],
        base: &Path,
        read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
    ) -> Option<Task> {
        let name = a.name.get_ref();
        // Where the formula text lives, and how to map an offset in it back to a file position.
        let (text, source, to_file, file): (String, SourceFile, Box<dyn Fn(usize) -> usize>, _) =
            match (&a.task, &a.task_file) {
                (Some(t), None) => {
                    let token = t.span();
                    let full = self.source.text.clone();
                    (
                        t.get_ref().clone(),
                        self.source.clone(),
                        Box::new(move |off| spans::string_offset(&full, token.clone(), off)),
                        None,
                    )
                }
                (None, Some(f)) => {
                    let path = base.join(f.get_ref());
                    match read_file(&path) {
                        Ok(content) => {
                            let formula_text = blank_comments(&content);
                            let spec = SourceFile::new(path.display().to_string(), content);
                            (formula_text, spec, Box::new(|off| off), Some(path))
                        }
                        Err(e) => {
                            self.error(
                                Kind::TaskFile,
                                f.span(),
                                format!("cannot read task_file `{}`: {e}", f.get_ref()),
                                "the path is relative to the mission file's folder",
                            );
                            return None;
                        }
                    }
                }
                (Some(t), Some(f)) => {
                    let message = "give either `task` or `task_file`, not both";
                    self.out.push(
                        Diagnostic::error(Kind::TaskMissing, self.source, f.span(), message)
                            .with_label(message)
                            .with_related(t.span(), "inline task here")
                            .with_help("remove one of them"),
                    );
                    return None;
                }
                (None, None) => {
                    self.error(
                        Kind::TaskMissing,
                        a.name.span(),
                        format!("agent `{name}` has no task"),
                        "add `task = 'F goal'` or `task_file = \"specs/goal.ltl\"`",
                    );
                    return None;
                }
            };
        let parsed = match ltl::parse(&text) {
            Ok(p) => p,
            Err(e) => {
                let span =
                    to_file(e.span.start)..to_file(e.span.end).max(to_file(e.span.start) + 1);
                self.out.push(
                    Diagnostic::error(
                        Kind::TaskSyntax,
                        &source,
                        span,
                        format!("task of `{name}`: {}", e.message),
                    )
                    .with_label(e.message.clone())
                    .with_help(e.hint),
                );
                return None;
            }
        };
        let mut known: Vec<&str> = world.map(|w| w.propositions()).unwrap_or_default();
        known.extend(actions.iter().map(|a| a.name.as_str()));
        let mut ok = true;
        if world.is_some() {
            for (atom, span) in &parsed.atoms {
                if !known.contains(&atom.as_str()) {
                    ok = false;
                    let file_span = to_file(span.start)..to_file(span.end);
                    let message = format!("task of `{name}` uses unknown proposition `{atom}`");
                    self.out.push(
                        Diagnostic::error(Kind::UnknownProposition, &source, file_span, message)
                            .with_label("not a region, region proposition or action of this agent")
                            .with_help(suggestion(atom, &known)),
                    );
                }
            }
        }
        if !ok {
            return None;
        }
        let whole = to_file(0)..to_file(text.trim_end().len()).max(to_file(0) + 1);
        if let Some(w) = world {
            // The regions this agent's plan reads (scenario::agent_regions): its octree tags each
            // leaf with a set of at most MAX_REGIONS of them; the world itself may have any number.
            let read = w
                .regions_read(
                    &parsed.formula.atoms(),
                    actions
                        .iter()
                        .flat_map(|a| a.regions.iter().map(String::as_str)),
                )
                .len();
            if read > MAX_REGIONS {
                self.out.push(
                    Diagnostic::error(
                        Kind::InvalidValue,
                        &source,
                        whole,
                        format!(
                            "the task of `{name}` reads {read} regions; one agent's plan reads at \
                             most {MAX_REGIONS}"
                        ),
                    )
                    .with_label("the regions of its propositions and its actions count")
                    .with_help(
                        "split the task between agents, or give the regions one visits alike a \
                         shared proposition with `props`",
                    ),
                );
                return None;
            }
        }
        match ltl::translate(&parsed.formula, ltl::TranslateOptions::default()) {
            Ok(automaton) if automaton.is_empty() => {
                self.out.push(
                    Diagnostic::error(
                        Kind::UnsatisfiableTask,
                        &source,
                        whole,
                        format!("the task of `{name}` is unsatisfiable"),
                    )
                    .with_label("no behaviour at all satisfies this formula")
                    .with_help("look for contradictory conjuncts, such as `G a & F !a`"),
                );
                return None;
            }
            Ok(_) => {}
            Err(e) => {
                self.out.push(
                    Diagnostic::error(
                        Kind::TaskSyntax,
                        &source,
                        whole,
                        format!("the task of `{name}` cannot be translated: {e}"),
                    )
                    .with_help("simplify the task"),
                );
                return None;
            }
        }
        Some(Task {
            text,
            formula: parsed.formula,
            file,
        })
    }
}
