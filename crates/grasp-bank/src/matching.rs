//! Picking a skill from a request.
//!
//! openpi clients name what they want only through the `prompt` key (the language
//! instruction); the bank adds a `skill` key. A request is resolved as follows
//! (first rule that applies):
//!
//! 1. `skill` (str): the skill of that exact name, else an error naming it and listing
//!    the known skills.
//! 2. `prompt` (or LeRobot's `task`), matched against the skills' instructions:
//!    1. exactly equal to an instruction, or to a skill name;
//!    2. equal after normalisation: case, surrounding whitespace, runs of whitespace
//!       and trailing `.`/`!` ignored;
//!    3. best token overlap: both texts are split into lowercase alphanumeric words,
//!       a few function words (`the`, `a`, `an`, `of`, `to`, `from`, `and`, `please`,
//!       `up`) are dropped, and the skill with the highest Jaccard similarity
//!       |P ∩ I| / |P ∪ I| wins, provided it reaches `min_score` (default 0.3) and is
//!       strictly above the runner-up; a tie is an error naming the tied skills.
//! 3. neither key: an error.

use crate::registry::SkillSpec;

/// Why no skill could be picked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatchError {
    /// `skill` names no skill.
    #[error("unknown skill {name:?}; known skills: {}", known.join(", "))]
    UnknownSkill {
        /// The requested name.
        name: String,
        /// The bank's skills.
        known: Vec<String>,
    },
    /// The prompt is too far from every instruction.
    #[error("prompt {prompt:?} matches no skill instruction (best overlap {best:.2} < {min:.2}); instructions: {}", known.join("; "))]
    NoMatch {
        /// The prompt.
        prompt: String,
        /// Best score reached.
        best: f64,
        /// Required score.
        min: f64,
        /// `name: instruction` of each skill.
        known: Vec<String>,
    },
    /// Two or more skills match the prompt equally well.
    #[error("prompt {prompt:?} matches several skills equally well: {}", tied.join(", "))]
    Ambiguous {
        /// The prompt.
        prompt: String,
        /// The tied skills.
        tied: Vec<String>,
    },
    /// The request has neither `skill` nor `prompt`.
    #[error("the observation names no skill: send a `skill` (one of {}) or a `prompt`", known.join(", "))]
    Missing {
        /// The bank's skills.
        known: Vec<String>,
    },
}

/// Default minimum token overlap for rule 2.3.
pub const DEFAULT_MIN_SCORE: f64 = 0.3;

const STOP_WORDS: &[&str] = &["the", "a", "an", "of", "to", "from", "and", "please", "up"];

/// The index of the skill with exactly this name.
///
/// # Errors
///
/// [`MatchError::UnknownSkill`] when no skill has that name.
pub fn by_name(name: &str, skills: &[SkillSpec]) -> Result<usize, MatchError> {
    skills
        .iter()
        .position(|s| s.name == name)
        .ok_or_else(|| MatchError::UnknownSkill {
            name: name.to_owned(),
            known: skills.iter().map(|s| s.name.clone()).collect(),
        })
}

/// The index of the skill whose instruction the prompt matches (rules 2.1 to 2.3).
///
/// # Errors
///
/// [`MatchError::NoMatch`] when no rule matches and the best token overlap is zero or below
/// `min_score`; [`MatchError::Ambiguous`] when several skills share the best overlap.
pub fn by_prompt(prompt: &str, skills: &[SkillSpec], min_score: f64) -> Result<usize, MatchError> {
    if let Some(i) = skills
        .iter()
        .position(|s| s.instruction == prompt || s.name == prompt)
    {
        return Ok(i);
    }
    let norm = normalise(prompt);
    if let Some(i) = skills
        .iter()
        .position(|s| normalise(&s.instruction) == norm)
    {
        return Ok(i);
    }
    let p = tokens(prompt);
    let scores: Vec<f64> = skills
        .iter()
        .map(|s| jaccard(&p, &tokens(&s.instruction)))
        .collect();
    let best = scores.iter().copied().fold(0.0, f64::max);
    if best < min_score || best == 0.0 {
        return Err(MatchError::NoMatch {
            prompt: prompt.to_owned(),
            best,
            min: min_score,
            known: skills
                .iter()
                .map(|s| format!("{}: {}", s.name, s.instruction))
                .collect(),
        });
    }
    let tied: Vec<usize> = (0..skills.len()).filter(|&i| scores[i] == best).collect();
    if tied.len() > 1 {
        return Err(MatchError::Ambiguous {
            prompt: prompt.to_owned(),
            tied: tied.iter().map(|&i| skills[i].name.clone()).collect(),
        });
    }
    Ok(tied[0])
}

/// The form rule 2.2 compares: trimmed, trailing `.`/`!` dropped, whitespace runs
/// collapsed, lowercase.
pub(crate) fn normalise(s: &str) -> String {
    s.trim()
        .trim_end_matches(['.', '!'])
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

fn tokens(s: &str) -> Vec<String> {
    let mut t: Vec<String> = s
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .filter(|w| !STOP_WORDS.contains(&w.as_str()))
        .collect();
    t.sort();
    t.dedup();
    t
}

fn jaccard(a: &[String], b: &[String]) -> f64 {
    let inter = a.iter().filter(|w| b.binary_search(w).is_ok()).count();
    let union = a.len() + b.len() - inter;
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::Registry;

    fn dinner() -> Vec<SkillSpec> {
        Registry::from_toml_str(include_str!("../data/dinner_skills.toml"))
            .unwrap()
            .into_skills()
    }

    fn pick(prompt: &str) -> Result<String, MatchError> {
        let s = dinner();
        by_prompt(prompt, &s, DEFAULT_MIN_SCORE).map(|i| s[i].name.clone())
    }

    #[test]
    fn exact_then_normalised() {
        assert_eq!(
            pick("Pick up the knife from the table").unwrap(),
            "pick_knife"
        );
        assert_eq!(pick("place_inside").unwrap(), "place_inside");
        assert_eq!(
            pick("  pick UP the fork   from the table. ").unwrap(),
            "pick_fork"
        );
    }

    #[test]
    fn token_overlap() {
        assert_eq!(pick("pick up the spoon").unwrap(), "pick_spoon");
        assert_eq!(
            pick("place it on the right of the plate").unwrap(),
            "place_right"
        );
        assert_eq!(
            pick("put the object left of the plate").unwrap(),
            "place_left"
        );
        assert_eq!(pick("knife").unwrap(), "pick_knife");
        assert!(pick("grab knife").is_err());
    }

    #[test]
    fn no_match_and_ties() {
        let e = pick("open the fridge").unwrap_err();
        assert!(matches!(e, MatchError::NoMatch { .. }), "{e}");
        assert!(e
            .to_string()
            .contains("pick_knife: Pick up the knife from the table"));
        let e = pick("pick up").unwrap_err();
        assert!(
            matches!(e, MatchError::Ambiguous { ref tied, .. } if tied.len() == 3),
            "{e}"
        );
        let e = pick("place object plate").unwrap_err();
        assert!(matches!(e, MatchError::Ambiguous { .. }), "{e}");
    }

    #[test]
    fn unknown_name_lists_known() {
        let e = by_name("pick_cup", &dinner()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown skill \"pick_cup\"; known skills: pick_knife, pick_fork, pick_spoon, \
             place_left, place_right, place_inside"
        );
    }
}
