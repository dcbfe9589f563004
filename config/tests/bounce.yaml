# The paper's bounce pulse (Sec 3.2, Fig 7): one raised-cosine pulse of 12.5 mm at 0.2 Hz on all posts.
profile: bounce
frequency: 0.2
duration: 8.0
