//! `lda derive`: warnings where the feedback no longer fits, and synthesis at scale.

mod feedback_fit;
mod scale;
