//! Enums of named choices (kernel families, precisions, metrics): each variant is declared
//! once with the name it has on the command line and in files, and that one list gives
//! `ALL`, `FromStr`, `Display` and the help text, so the library needs no argument parser.

/// Declares a fieldless enum whose variants each carry a name (`Variant = "name"`), with
/// `ALL` (declaration order), `name()`, `names()` ("a, b or c", for help and errors),
/// `FromStr` (exact names; the error lists them) and `Display` (the name). It derives
/// `Clone, Copy, Debug, PartialEq, Eq`; further derives (`Default`, `Hash`, ...) are the
/// caller's, written on the enum as usual.
#[macro_export]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $($(#[$vmeta:meta])* $variant:ident = $str:literal),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $vis enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The variant's name, as the command line and files spell it.
            pub const fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $str),+
                }
            }

            /// Every name as "a, b or c", for help text and errors.
            pub fn names() -> String {
                $crate::choice::join_names(Self::ALL.iter().map(|v| v.name()))
            }
        }

        impl std::str::FromStr for $name {
            type Err = String;

            fn from_str(s: &str) -> std::result::Result<Self, String> {
                Self::ALL
                    .iter()
                    .copied()
                    .find(|v| v.name() == s.trim())
                    .ok_or_else(|| format!("unknown value '{s}': expected {}", Self::names()))
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

/// `names` joined as "a, b or c" ("a" alone, "a or b" for two).
pub fn join_names<S: AsRef<str>>(names: impl IntoIterator<Item = S>) -> String {
    let names: Vec<S> = names.into_iter().collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => {
            let rest: Vec<&str> = rest.iter().map(AsRef::as_ref).collect();
            format!("{} or {}", rest.join(", "), last.as_ref())
        }
        Some((only, _)) => only.as_ref().to_string(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    crate::named_enum! {
        /// A test enum.
        enum Fruit {
            /// An apple.
            Apple = "apple",
            /// A blood orange.
            BloodOrange = "blood-orange",
        }
    }

    #[test]
    fn names_parse_and_print_both_ways() {
        assert_eq!(Fruit::ALL, &[Fruit::Apple, Fruit::BloodOrange]);
        assert_eq!("blood-orange".parse::<Fruit>(), Ok(Fruit::BloodOrange));
        assert_eq!(Fruit::BloodOrange.to_string(), "blood-orange");
        assert_eq!(
            "pear".parse::<Fruit>(),
            Err("unknown value 'pear': expected apple or blood-orange".to_string())
        );
    }

    #[test]
    fn join_names_reads_as_a_list() {
        assert_eq!(super::join_names(["a"]), "a");
        assert_eq!(super::join_names(["a", "b"]), "a or b");
        assert_eq!(super::join_names(["a", "b", "c"]), "a, b or c");
        assert_eq!(super::join_names(Vec::<String>::new()), "");
    }
}
