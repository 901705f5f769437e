//! The text of an error as users read it, the same from the command line
//! and from Python: the error and its causes, outermost first.

/// The error and its causes, outermost first, joined by `: `, each once:
/// a cause whose text the message already holds (library errors often
/// quote their cause) is not repeated.
pub fn chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut message = String::new();
    let mut next = Some(error);
    while let Some(cause) = next {
        let text = cause.to_string();
        if !message.contains(&text) {
            if !message.is_empty() {
                message.push_str(": ");
            }
            message.push_str(&text);
        }
        next = cause.source();
    }
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("outer")]
    struct Outer(#[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("quoting: {0}")]
    struct Quoting(#[source] std::io::Error);

    #[test]
    fn causes_follow_once() {
        let io = || std::io::Error::other("disk full");
        assert_eq!(chain(&Outer(io())), "outer: disk full");
        assert_eq!(chain(&Quoting(io())), "quoting: disk full");
    }
}
