//! The paper's findings (its results section), each checked against what this study
//! measured. A finding is a list of [`Check`]s; each check states its measurement and
//! numbers and passes, fails, or could not be made (runs missing or too short, with
//! the reason). The finding's verdict follows from its checks: reproduced when every
//! check was made and passed, not reproduced when one made check failed, otherwise
//! not measurable. The measurements themselves are in [`super::checks`].

use serde::Serialize;

/// A finding's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every check was made and agrees with the paper.
    Reproduced,
    /// A check was made and disagrees.
    NotReproduced,
    /// Some check could not be made at this resolution / length of run.
    NotMeasurable,
}

impl Verdict {
    /// In words.
    pub fn words(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::NotReproduced => "not reproduced",
            Verdict::NotMeasurable => "not measurable at this resolution",
        }
    }
}

/// One measured part of a finding.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What the paper says, for this part.
    pub claim: String,
    /// How it was measured and what came out.
    pub measured: String,
    /// The numbers, by name.
    pub numbers: Vec<(String, f64)>,
    /// Some(agrees) when measured; None when not measurable.
    pub pass: Option<bool>,
    /// Why it could not be measured (empty when measured).
    pub reason: String,
}

impl Check {
    /// A check that was made.
    pub fn made(
        claim: impl Into<String>,
        measured: impl Into<String>,
        numbers: Vec<(String, f64)>,
        pass: bool,
    ) -> Self {
        Self {
            claim: claim.into(),
            measured: measured.into(),
            numbers,
            pass: Some(pass),
            reason: String::new(),
        }
    }

    /// A check that could not be made, and why.
    pub fn unmeasurable(claim: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            claim: claim.into(),
            measured: String::new(),
            numbers: Vec::new(),
            pass: None,
            reason: reason.into(),
        }
    }
}

/// One of the paper's findings with its checks.
#[derive(Debug, Clone, Serialize)]
pub struct Finding {
    /// Short id, e.g. `ld1_constant`.
    pub id: &'static str,
    /// The finding as the paper states it.
    pub statement: &'static str,
    /// The checks.
    pub checks: Vec<Check>,
    /// The verdict (see the module docs).
    pub verdict: Verdict,
}

impl Finding {
    /// A finding with the verdict its checks give.
    pub fn new(id: &'static str, statement: &'static str, checks: Vec<Check>) -> Self {
        let verdict = verdict(&checks);
        Self {
            id,
            statement,
            checks,
            verdict,
        }
    }
}

/// The verdict of a list of checks (see the module docs).
pub fn verdict(checks: &[Check]) -> Verdict {
    if checks.iter().any(|c| c.pass == Some(false)) {
        Verdict::NotReproduced
    } else if !checks.is_empty() && checks.iter().all(|c| c.pass == Some(true)) {
        Verdict::Reproduced
    } else {
        Verdict::NotMeasurable
    }
}

/// The paper's findings, in its order: (id, statement).
pub const FINDINGS: [(&str, &str); 8] = [
    (
        "ld1_constant",
        "l/d = 1: after a short adjustment the capsule velocity and perimeter stretch are constant; the r/d = 0.75 capsule stretches most.",
    ),
    (
        "xcm_lag",
        "l/d = 2.5 and 5: the x_cm traces of r/d = 0.25 and 0.5 lie close; r/d = 0.75 lags, the lag appearing at the injection into the reservoir (t* ~ 7.5).",
    ),
    (
        "ucm_traces",
        "u_cm,x traces: ordered by r/d in the channel, then falling rapidly to similar values in the reservoir set by l/d, with little effect of r/d.",
    ),
    (
        "secondary_peak",
        "l/d = 5, r/d = 0.75: a secondary peak of u_cm,x at t* ~ 8.",
    ),
    (
        "stretch",
        "Perimeter stretch: roughly constant in the channel, larger for larger r/d; at the ejection it first decreases and then increases sharply, then relaxes in the reservoir; most pronounced at l/d = 5, r/d = 0.75.",
    ),
    (
        "one_capsule_vortices",
        "One capsule, t* = 5: the relative field shows a vortex pair near the walls travelling with the capsule; t* = 10: a counter-rotating pair at its trailing side; t* = 20: no marked influence.",
    ),
    (
        "three_capsules",
        "Three capsules, t* = 10 (in the reservoir): capsules 2 and 3 travel faster than the flow without capsules, capsule 1 slower; capsule 3 moves fastest overall and draws away from 1 and 2; capsule 1 stretches most; oscillations strongest for capsule 3.",
    ),
    (
        "small_capsules_width",
        "For r/d = 0.25 the effect of the train is almost imperceptible; beyond a given l/d the reservoir width has no noticeable influence.",
    ),
];

/// The statement of finding `id`.
pub fn statement(id: &str) -> &'static str {
    FINDINGS
        .iter()
        .find(|(i, _)| *i == id)
        .map_or("", |(_, s)| *s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdict_needs_every_check_made() {
        let ok = Check::made("a", "b", vec![], true);
        let bad = Check::made("a", "b", vec![], false);
        let none = Check::unmeasurable("a", "too short");
        assert_eq!(verdict(std::slice::from_ref(&ok)), Verdict::Reproduced);
        assert_eq!(verdict(&[ok.clone(), none.clone()]), Verdict::NotMeasurable);
        assert_eq!(verdict(&[ok, none.clone(), bad]), Verdict::NotReproduced);
        assert_eq!(verdict(&[]), Verdict::NotMeasurable);
        assert_eq!(verdict(&[none]), Verdict::NotMeasurable);
    }
}
